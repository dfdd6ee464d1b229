# Low-level controller (500 Hz) and receding-horizon loop for HKD-MPC closed loop.
# Numbers from shared/facts/hkd-mpc.md, "Low-level controller" and "MPC timing", stated for
# the Mini Cheetah; `size` scales them to any other robot (quadretarget.robots.size).
control_dt: 0.002        # s, 500 Hz
replan_ticks: 11         # MPC request every 11 ticks = 22 ms (~50 Hz)
# One preset for every robot: a number named here is multiplied by (m / mass)^a (l / l_ref)^b,
# [a, b] as given (m: the robot's mass, l: its thigh + calf, l_ref: the Mini Cheetah's);
# `pose`: joint by joint x the robot's standing pose / the Mini Cheetah's (0, -0.8, 1.6).
size:
  robot: mini_cheetah
  mass: 8.9              # kg (the Mini Cheetah's 8.85)
  rules:
    stand.start_q: pose
    stand.kp: [1, 0]
    stand.kd: [1, 0]
    swing.kp: [1, 0]
    swing.kd: [1, 0]
    swing.joint_damping: [1, 0]
    stance.kd: [1, 0]
    stance.joint_damping: [1, 0]
mpc_preset: mpc_default  # MPC weights preset (quadretarget.mpc)
# The SRB model's stance forces already carry the legs' weight: add the legs' own gravity
# torques (Pinocchio, URDF masses), else the feet push harder than planned.
leg_gravity_compensation: true
# The joints' dry friction and viscous damping (robot registry) are added while walking.
joint_friction_compensation: true
friction_velocity: 0.05   # rad/s, tanh smoothing of sign(qd)
# Latency compensation: a plan requested at t is solved from the state predicted for
# t + the expected lag (fixed latency, else the last solve's wall time) along the plan in
# use, and starts there (runtime.loop): the plan no longer starts in the past.
latency_compensation: true
# Plan feedback: between replans the low level applies the MPC's local policy, the stance
# forces corrected at every 2 ms tick by the solver's feedback gains on the body state's
# error from the plan (f = f_k + K_k (x - x_k)), not only the plan's open-loop forces.
plan_feedback: true
# What the controller reads: estimated, a simulated IMU (noise, bias), noisy encoders and a
# linear Kalman filter over the IMU's acceleration and the stance legs' kinematics
# (runtime.estimator, preset estimator_default), as a robot has; true, the simulator's
# state (ground truth: `retarget --state true`). Estimated since its slip gate
# (estimator_default kalman.slip_gate) and the MPC's friction pyramid 0.45: `reproduce
# --margins` (whole references, measured lag) holds every paper case and its 40 ms,
# +30 % and mu 0.5 runs with it (before, on mu 0.5 the Laikago pace fell at 2.5 s and the
# A1 left turn at 13.4 s), RMS within 0.01 of the true state's.
state: estimated
# Self-collision as on hardware: the simulated target's legs collide with each other (each
# leg's links against the other legs'; pairs touching in the nominal stance and a leg's
# own or the trunk's links left out), in MuJoCo and PyBullet. Leg-leg contacts are counted
# (leg_contact_ticks, per pair) and are not falls. false (`--self-collision off`): the
# paper's simulation, where the legs pass through each other.
self_collision: true
# The controller keeps the legs apart (false: as the paper's controller, which did not):
# the MPC's legs' distance constraint (mpc preset constraints.leg_gap: front and hind legs'
# footholds keep a lateral gap in the heading frame) and the swing curve that keeps the
# swing shank clearance x the pair's nominal foot spacing (Mini Cheetah 0.222 m: 4.4 cm)
# from the other leg of its pair's shank (control.swing).
leg_avoidance:
  enabled: true
  clearance: 0.2      # x the pair's foot spacing, between the shanks' centre lines
# Load estimation: an unknown payload makes the body sag and roll (+30 % of the Mini
# Cheetah's mass felled the A1 trot roll-out in its blend-in at 0.93 s). Over each window
# the mass the stance legs carry is estimated from the vertical momentum balance
# (sum of commanded vertical stance forces over the window = M (g T + dv_z)), and the MPC's
# stance forces are scaled by estimate / model mass (runtime.load); the MPC keeps its model.
# Integral action on velocity: the forward and lateral CoM velocity errors (reference's
# heading frame) integrate into a bias on the velocity the MPC tracks; the robot otherwise
# lags a learned motion's speed (A1 left turn: 7.6 cm/s slower on average, most of its
# velocity error slower than a stride).
velocity_integral:
  enabled: true
  time: 0.5          # s
  max: 0.3           # m/s per component
# Integral action on attitude: the pitch and roll errors integrate into a bias on the
# attitude the MPC tracks. The single rigid body misses the target's own attitude by a
# steady offset (learned references, measured: pitch 0.029-0.032 rad below the reference
# on average for the A1 trot and the left turn), which the MPC's proportional weights
# leave in place.
attitude_integral:
  enabled: true
  time: 1.0          # s
  max: 0.1           # rad per component
load:
  enabled: true
  window: 0.25       # s
  gain: 0.5          # share of each new estimate taken
  min_scale: 0.8
  max_scale: 1.6
# The swing legs' joint angles in the MPC's measured state are always the plan in use's
# prediction (the low level swings along its own Bezier curve, not the MPC's joint plan;
# measured angles fed back a foot that the MPC then tried to bring down for its touchdown
# by moving the body). The measured alternative (former key swing_joint_state) was
# deleted; MuJoCo, 20 s, 3/6 ms lag, measured -> planned: built-in trot pitch 0.051 ->
# 0.014 (vx 0.016 -> 0.050, it walks a little slow), A1 CSV pitch 0.031 -> 0.018, A1 trot
# roll-out falls at 1.6 s -> runs 20 s (roll 0.069), Laikago pace roll-out runs 20 s at
# both lags (measured: falls at 19.6 s at 6 ms).
stand:
  start_q: [0.0, -1.3, 2.6]   # crouched start, rad (abad, hip, knee)
  duration: 1.0               # s, joint-PD interpolation to the nominal pose
  hold: 0.3                   # s, hold before the MPC takes over
  kp: [100.0, 50.0, 50.0]     # N m/rad
  kd: [2.0, 2.0, 2.0]         # N m s/rad
swing:
  height: 0.04                # m, h of the swing curve (facts 0.06-0.08; 0.04: A1 left turn vy RMS 0.17 -> 0.14)
  kp: [700.0, 700.0, 400.0]   # N/m, Cartesian PD, body axes
  kd: [7.0, 7.0, 7.0]         # N s/m
  joint_damping: 0.15         # N m s/rad (0.1-0.2)
  foothold_window: 0.002      # s, moving average of the MPC foothold (facts 0.04; one tick: the turn's footholds move with its yaw)
  touchdown_depth: 0.0        # m below the foot-on-ground height
  # + leg mass block x the curve's acceleration (M_l J_l^-1 R^T a_des). With the planned
  # swing joints, MuJoCo 20 s at 3/6 ms lag, off -> on: built-in trot vx 0.050 -> 0.014,
  # pitch 0.014 -> 0.008; pace roll 0.087/0.108 -> 0.056/0.073; A1 trot roll-out vx
  # 0.19 -> 0.077 (passes); A1 left turn fell at 2-5 s -> runs 20 s (roll 0.079/0.090,
  # vy 0.168/0.157); Laikago pace roll 0.125/0.148 -> 0.099/0.123
  feedforward: true
stance:
  kd: [15.0, 15.0, 15.0]      # N s/m (facts 7)
  joint_damping: 0.0          # N m s/rad
fall:
  max_tilt_deg: 40.0
  min_height_ratio: 0.5
  body_contact: true
# The per-tick log (core.log.LogWriter, 624 bytes a tick: 187 MB for 10 minutes): kept in
# memory for a run of up to in_memory_s of tracking; a longer run streams it to temporary
# files chunk_s of ticks at a time and its log reads them back memory-mapped, so memory
# stays flat (log.npz the same either way).
log:
  in_memory_s: 60.0   # s (18.7 MB)
  chunk_s: 10.0       # s of ticks per chunk (3.1 MB)
