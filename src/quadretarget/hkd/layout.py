"""Index layout of the HKD problem's per-node parameter vectors.

The state x [24] and control u [24] are laid out in :mod:`quadretarget.core.state`
(re-exported here: ``NX``, ``NU``, ``N_LEGS``, ``leg``, ``force``).

Running-node parameters ``par`` [NP] (one row per node, node N = terminal):
  c [4] stance flags (0/1), xr [24] reference state, ur [24] reference control,
  wx [24] state weights (legs: swing-joint weight or foot-regularization weight, chosen
  by c), wu [24] control weights, up [24] previous solution's control, ws [24] smoothness
  weights, bar [4] (eps_friction, delta_friction, eps_clearance, delta_clearance),
  glob [2] (dt s, friction coefficient mu).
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
P_BAR = slice(148, 152)
P_GLOB = slice(152, 154)
NP = 154

R_CPREV = slice(0, 4)
R_CNEXT = slice(4, 8)
R_QDEF = slice(8, 20)
R_SIGMA = slice(20, 24)
R_LAM = slice(24, 28)
NR = 28

