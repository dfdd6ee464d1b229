"""Index layout of the HKD state, control and per-node parameter vectors.

State x [24]: eul [0:3] (yaw, pitch, roll, rad), p [3:6] CoM world (m), w [6:9] body
angular velocity (rad/s, body frame), v [9:12] CoM velocity world (m/s), then per leg
l = 0..3 (FR, FL, HR, HL) qd [12+3l : 15+3l]: canonical joint angles while the leg swings,
world foot-sphere centre while it stands (on the ground its z is ``robot.foot_radius``).

Control u [24]: f [0:12] world ground-reaction force per leg (N), qdot [12:24] joint
velocities (rad/s, used only while the leg swings).

Running-node parameters ``par`` [NP] (one row per node, node N = terminal):
  c [4] stance flags (0/1), xr [24] reference state, ur [24] reference control,
  wx [24] state weights (legs: swing-joint weight or foot-regularization weight, chosen
  by c), wu [24] control weights, up [24] previous solution's control, ws [24] smoothness
  weights, bar [4] (eps_friction, delta_friction, eps_clearance, delta_clearance),
  glob [2] (dt s, friction coefficient mu).
Reset-node parameters ``rpar`` [NR]: c_prev [4], c_next [4], q_default [12] (swing joint
angles after lift-off), sigma [4], lam [4] (touchdown augmented Lagrangian per leg).
"""

NX = 24
NU = 24
N_LEGS = 4

P_C = slice(0, 4)
P_XR = slice(4, 28)
P_UR = slice(28, 52)
P_WX = slice(52, 76)
P_WU = slice(76, 100)
P_UP = slice(100, 124)
P_WS = slice(124, 148)
P_BAR = slice(148, 152)
P_GLOB = slice(152, 154)
NP = 154

R_CPREV = slice(0, 4)
R_CNEXT = slice(4, 8)
R_QDEF = slice(8, 20)
R_SIGMA = slice(20, 24)
R_LAM = slice(24, 28)
NR = 28


def leg(i: int) -> slice:
    """Slice of leg ``i``'s qd (state) or qdot / force triple."""
    return slice(12 + 3 * i, 15 + 3 * i)


def force(i: int) -> slice:
    return slice(3 * i, 3 * i + 3)
