# HKD-MPC (quadretarget.mpc) for every motion. Numbers from shared/facts/hkd-mpc.md
# (paper-era trot weights, constraint and solver settings) unless noted.
dt: 0.011                 # s, forward Euler step (paper)
nodes: 42                 # horizon 0.462 s (paper)
# The shortest contact phase a reference hands the MPC, in nodes: a one-node phase is one
# Euler step, in which a swing foot cannot leave the ground and come back, nor a stance
# leg build up its force; references from roll-outs merge shorter phases (their clean-up,
# quadretarget.reference.from_rollout), and take dt above as their step.
min_phase_nodes: 2
body_inertia: articulated # rigid-body inertia: articulated (legs torque-controlled) or composite
q_default: [0.0, -0.8, 1.8]   # swing joint angles after lift-off, canonical (paper)
# Horizontal force reference: static (zero, paper era) or accelerating (the reference's
# m a_xy over the stance feet). Whole references, 3 ms lag, static -> accelerating: A1
# trot RMS vx 0.080 -> 0.039, vy 0.095 -> 0.067; A1 left turn vx 0.088 -> 0.051, vy
# 0.105 -> 0.094 (its 1.6 Hz sway tracked with gain 0.33 -> 0.57), pitch 0.045 -> 0.057;
# Laikago pace vx 0.073 -> 0.038, vy 0.088 -> 0.093; MC trot vx 0.094 -> 0.046. With the
# vertical acceleration too: left turn vx 0.057, vy 0.099 (worse; not offered).
force_reference: accelerating
weights:
  # pitch 8 (paper-era trot 5): a trotting leg cycle (forward high in swing, backward
  # low in stance) turns the base nose-up at about 0.05 rad/s with no net angular
  # momentum, a drift the single rigid body cannot see. Built-in trot, 20 s, pitch RMS:
  # 5 -> 0.070 MuJoCo / 0.087 PyBullet, 8 -> 0.061 / 0.076, 15 -> 0.046 / 0.059, but at
  # 10 and above 84-node replans under state noise fail (test_mpc_trot noisy test)
  eul: [10.0, 20.0, 20.0]  # yaw pitch roll
  pos: [0.0, 0.0, 20.0]   # CoM forward, left, up (the reference's heading frame)
  omega: [0.5, 0.1, 0.5]  # body angular velocity
  # CoM velocity forward, left, up (heading frame; was world x y z: a turning reference
  # lost its forward weight, left turn RMS vy 0.135 -> 0.12 at 3 ms). Left 20 (was 1): with
  # a weak lateral weight the velocity integral (control preset) drove a 0.35 Hz lateral
  # sway the reference does not have (A1 left turn: 30 % of its vy error; a faster
  # integral, 0.3 s, made it 0.144). Whole references, 3 ms lag, RMS vy left 1 -> 20: A1
  # left turn 0.096 -> 0.085, the same onto the A1 itself 0.121 -> 0.089, Laikago pace
  # 0.094 -> 0.083, A1 trot 0.068 -> 0.065, MC trot 0.064 -> 0.062 (vx, z, angles within
  # 0.002). 30 and above: 84-node replans of the composite-inertia model under state noise
  # fail (test_mpc_trot noisy test; at 40 the left turn's vy is 0.074).
  vel: [10.0, 20.0, 10.0]
  swing_joint: [0.5, 0.5, 0.5]   # abad hip knee of a swinging leg
  foot: [0.0, 20.0, 0.0]  # stance foot minus CoM vs reference, heading frame (lateral only)
  # force / joint-velocity regularization: the paper-era trot used 0.2 / 0.5, pace 0.1 /
  # 0.01, turn 0.01 / 0.01. With 0.2 the forces' pull toward their reference outweighed
  # the attitude weights (a 1 N deviation cost as much as 0.2 rad of roll), and the swing
  # joint velocities' 0.5 made the MPC sink the body 1.5 cm and trot 15 % slow in its own
  # model (fewer joint radians to reach the ground): one set for every motion.
  force: 0.005            # N^-2 vs the static vertical split
  joint_velocity: 0.05    # (rad/s)^-2 of a swinging leg
  smooth_force: 0.0       # toward the previous solution (paper: "smoothness")
  smooth_joint_velocity: 0.0
terminal:
  scale: 20.0
  body_scale: [0.5, 0.5, 0.5, 0, 0, 15, 1, 0.5, 1, 1, 1, 1]
  joint_scale: 0.5
  foot_scale: 20.0
constraints:
  # The friction pyramid the plans keep to (paper era 0.6). 0.45: ground of friction 0.5
  # (the friction margin of `reproduce --margins`) no longer makes the feet slip through the turn. A1 left turn
  # roll-out on mu 0.5, fixed lag 2 / 4 / 6 ms, 0.6 -> 0.45: true state RMS vy 0.110 /
  # 0.129 / 0.088 -> 0.089 / 0.097 / 0.085; the state estimator's held 2 of 3 (fell at 13.4
  # s) -> 3 of 3. On nominal ground (friction 1, 3 ms) the paper cases, the MC trot and
  # the authors' A1 trot CSV change by at most 0.004 in any RMS.
  friction_mu: 0.45
  friction_eps: 0.1
  friction_delta: 1.0     # N
  clearance_eps: 0.1
  clearance_delta: 0.01   # m
  touchdown_sigma: 100.0
  touchdown_lambda: 0.0
  # The legs' distance constraint (hkd.symbolic): front legs and hind legs keep a lateral
  # gap, in the body's heading frame, between their footholds, swing feet and swing
  # knees of at least ratio x the pair's nominal foot spacing (Mini Cheetah: 0.222 m);
  # a relaxed barrier (its own generated code; enabled false: the model without it). A
  # leg that lifted off counts with its last foothold over the first `lifting` share of
  # its swing (the model's joints jump to q_default at lift-off; the real foot does not).
  leg_gap:
    enabled: true
    ratio: 0.25
    slope: 0.9            # gap relief per m of the feet's fore-aft distance
    soft: 0.02            # m, its rounding
    eps: 0.01
    delta: 0.01           # m
    lifting: 0.5
  rules:
    touchdown_tol: 0.002  # m (facts: 0.01; tighter for the < 3 mm requirement)
    sigma_factor: 6.0
    sigma_max: 1.0e+6
    violation_tol: 0.003
    eps_factor: 7.0
    eps_max: 1000.0
    delta_factor: 0.1
    delta_min: 0.001
solver:                   # every replan: 3 outer x 1 inner (paper)
  max_outer: 3
  max_inner: 1
  alphas: [1.0, 0.1, 0.01, 0.001]
  armijo: 0.01
first_solver:             # first solve: 15 outer x 10 inner
  max_outer: 15
  max_inner: 10
  alphas: [1.0, 0.1, 0.01, 0.001]
  armijo: 0.01
# One preset for every robot: the numbers of this file are stated for the Mini Cheetah; a
# number named in size.rules is multiplied by (m / mass)^a (l / l_ref)^b, [a, b] as given
# (m: the robot's mass, l: its thigh + calf, l_ref: the Mini Cheetah's); `pose`: joint by
# joint x the robot's standing pose / the Mini Cheetah's, inside its joint limits. Each
# weight keeps its term's share of the cost under dynamic similarity (lengths as l, times
# as sqrt(l / g), forces as m g): a weight on a squared force goes as m^-2, on a squared
# position as l^-2, on a squared velocity as 1/l, on a squared angular or joint velocity as
# l; the barriers' relaxations are in N (x m) and m (x l), the touchdown penalty in m^-2.
size:
  robot: mini_cheetah    # its own mass and leg length: every rule is exactly 1 on it
  rules:
    q_default: pose
    weights.force: [-2, 0]
    weights.pos: [0, -2]
    weights.vel: [0, -1]
    weights.omega: [0, 1]
    weights.foot: [0, -2]
    weights.joint_velocity: [0, 1]
    constraints.friction_delta: [1, 0]
    constraints.clearance_delta: [0, 1]
    constraints.touchdown_sigma: [0, -2]
    constraints.rules.touchdown_tol: [0, 1]
