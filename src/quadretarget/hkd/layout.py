"""Index layout of the HKD problem's per-node parameter vectors.

The state x [24] and control u [24] are laid out in :mod:`quadretarget.core.state`
(re-exported here: ``NX``, ``NU``, ``N_LEGS``, ``leg``, ``force``).

Running-node parameters ``par`` [NP] (one row per node, node N = terminal):
  c [4] stance flags (0/1), xr [24] reference state, ur [24] reference control,
  wx [24] state weights (legs: swing-joint weight or foot-regularization weight, chosen
  by c), wu [24] control weights, up [24] previous solution's control, ws [24] smoothness
  weights, bar [6] (eps_friction, delta_friction, eps_clearance, delta_clearance,
  eps_leg_gap, delta_leg_gap), glob [2] (dt s, friction coefficient mu), gap [2] (the
  smallest lateral gap between the front legs and between the hind legs, m, then the
  slope and the rounding length of its relief with the feet's fore-aft distance), lift [8]
  (per leg x, y world m: where a leg that lifted off stands in for its forward
  kinematics in the gap, its last foothold), lift_on [4] (per leg 1 where it does) and
  touchdown [4] (per leg 1 where it lands at the next node); gap, lift, lift_on and
  touchdown are read by a library generated with the legs' distance constraint only.
Reset-node parameters ``rpar`` [NR]: c_prev [4], c_next [4], q_default [12] (swing joint
angles after lift-off), sigma [4], lam [4] (touchdown augmented Lagrangian per leg).
"""

from quadretarget.core.state import N_LEGS, NU, NX, force, leg

__all__ = ["NX", "NU", "N_LEGS", "leg", "force", "NP", "NR"]

P_C = slice(0, 4)
P_XR = slice(4, 28)
P_UR = slice(28, 52)
P_WX = slice(52, 76)
P_WU = slice(76, 100)
P_UP = slice(100, 124)
P_WS = slice(124, 148)
P_BAR = slice(148, 154)
P_GLOB = slice(154, 156)
P_GAP = slice(156, 160)
P_LIFT = slice(160, 168)
P_LIFT_ON = slice(168, 172)
P_TD = slice(172, 176)
NP = 176

R_CPREV = slice(0, 4)
R_CNEXT = slice(4, 8)
R_QDEF = slice(8, 20)
R_SIGMA = slice(20, 24)
R_LAM = slice(24, 28)
NR = 28

