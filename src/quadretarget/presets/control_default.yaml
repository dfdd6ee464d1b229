# Low-level controller (500 Hz) and receding-horizon loop for HKD-MPC closed loop.
# Numbers from shared/facts/hkd-mpc.md, "Low-level controller" and "MPC timing", stated for
# the Mini Cheetah; `size` scales them to any other robot (quadretarget.robots.size).
control_dt: 0.002        # s, 500 Hz
replan_ticks: 11         # MPC request every 11 ticks = 22 ms (~50 Hz)
# One preset for every robot: the numbers of this file are stated for the Mini Cheetah; a
# number named in size.rules is multiplied by (m / mass)^a (l / l_ref)^b, [a, b] as given
# (m: the robot's mass, l: its thigh + calf, l_ref: the Mini Cheetah's 0.40 m); `pose`:
# joint by joint x the robot's standing pose / the Mini Cheetah's (0, -0.8, 1.6), inside the
# robot's joint limits. The exponents are dynamic similarity: lengths go as l, times as
# sqrt(l / g), forces as m g, so a Cartesian stiffness (N/m) as m / l, a damping (N s/m) as
# m / sqrt(l), a joint stiffness (N m/rad) as m l, a joint damping (N m s/rad) as m l^1.5, a
# velocity as sqrt(l). Built-in trot, pace and turn, 10 s, 3 ms lag, before (gains x mass
# only) -> after: a 52 kg ANYmal C trotting 1 m/s roll 0.078 -> 0.026, pacing yaw 0.086 ->
# 0.013; the Go2 scaled to 51 kg pitch 0.029 -> 0.009; the Mini Cheetah bit for bit.
size:
  robot: mini_cheetah
  mass: 8.9              # kg, the mass the gains are stated for (the Mini Cheetah's 8.85)
  rules:
    stand.start_q: pose          # the crouch the stand-up starts from
    stand.kp: [1, 1]
    stand.kd: [1, 1.5]
    stand.duration: [0, 0.5]
    stand.hold: [0, 0.5]
    swing.height: [0, 1]
    swing.kp: [1, -1]
    swing.kd: [1, -0.5]
    swing.joint_damping: [1, 1.5]
    stance.kd: [1, -0.5]
    stance.joint_damping: [1, 1.5]
    friction_velocity: [0, -0.5]
    velocity_integral.time: [0, 0.5]
    velocity_integral.max: [0, 0.5]
    attitude_integral.time: [0, 0.5]
    load.window: [0, 0.5]
    swing.capture_deadband: [0, 0.5]
    swing.capture_max: [0, 1]
    swing.rough_deadband: [0, 1]
    swing.rough_max: [0, 1]
    recovery.speed: [0, 0.5]
    recovery.window: [0, 0.5]
    recovery.hold: [0, 0.5]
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
  # Capture-point step adjustment: each swing target moves by capture_gain x sqrt(z_ref / g)
  # x the CoM velocity's error from the reference's less capture_deadband (the error's
  # capture point), at most capture_max; within the dead band the MPC's footholds are
  # kept. Off: on top of the MPC's own footholds (which follow the measured state) it
  # stepped too far. `sweep stress`, built-in trot, pushes up to 1 m/s at four stride
  # phases: 123/128 held without, 90/128 with gain 1 (shanks on the ground after lateral
  # pushes); without the dead band the A1 trot roll-out fell at 1.6 s.
  capture_gain: 0.0
  capture_deadband: 0.25      # m/s
  capture_max: 0.1            # m
  # Rough ground: the swing curve's height grows by rough_gain x (r - rough_deadband), at
  # most rough_max, where r is the running mean of how far each stance foot, 20 ms into
  # its stance, stands above or below the other feet's last stances (0 on flat ground).
  rough_gain: 2.0
  rough_deadband: 0.005       # m
  rough_max: 0.06             # m
stance:
  kd: [15.0, 15.0, 15.0]      # N s/m (facts 7)
  joint_damping: 0.0          # N m s/rad
# Step timing after a disturbance: while the CoM velocity's error from the reference's is
# more than `speed` above its running mean over `window` (a push, not a motion tracked
# loosely all along), and `hold` s after, the MPC tracks the reference with its flights
# filled by the stance before them, so a pushed body is not thrown into a flight it cannot
# steer in (the authors' A1 trot CSV runs with 66 ms flights; a reference without flights:
# no change). On the error itself (no mean) the A1 pace_03 was in recovery most of its
# run and fell at 7.2 s instead of 15.9 s.
recovery:
  enabled: true
  speed: 0.4          # m/s
  window: 1.0         # s
  hold: 0.4           # s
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
