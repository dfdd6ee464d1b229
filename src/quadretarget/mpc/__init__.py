"""Receding-horizon HKD-MPC: :class:`HKDMPC` turns (t, measured state) into a :class:`Plan`.

Usage (the closed loop, 50 Hz)::

    mpc = HKDMPC("mini_cheetah", reference)            # settings: preset mpc_default
    x = mpc.measured_state(t, com_pos, eul, omega_body, vel_world, q12, feet_world)
    plan = mpc.solve(t, x)                             # Plan, time-stamped at t
    k = plan.at(t_now); plan.forces[k], plan.footholds
"""

from quadretarget.mpc.controller import HKDMPC
from quadretarget.mpc.plan import Plan, measured_state
from quadretarget.mpc.settings import MPCSettings, load_mpc_settings

__all__ = ["HKDMPC", "MPCSettings", "Plan", "load_mpc_settings", "measured_state"]
