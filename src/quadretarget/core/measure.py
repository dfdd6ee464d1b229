"""The one function that builds an HKD state from measurements: :func:`measured_state`."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from quadretarget.core.state import leg_coordinates, pack
from quadretarget.errors import QuadretargetError

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots.model import Robot

__all__ = ["measured_state"]


def measured_state(
    robot: Robot,
    com_pos: np.ndarray,
    eul: np.ndarray,
    omega_body: np.ndarray,
    vel_world: np.ndarray,
    q: np.ndarray,
    feet_world: np.ndarray | None,
    contact: np.ndarray,
) -> np.ndarray:
    """HKD state (24,) from measurements (layout :mod:`quadretarget.core.state`).

    com_pos (3,) CoM world, m; eul (3,) [yaw, pitch, roll]; omega_body (3,) rad/s;
    vel_world (3,) CoM velocity, m/s; q (12,) canonical joint angles; feet_world (4,3)
    world foot-sphere centres (None: computed by FK from q and the pose); contact (4,)
    bool: the stance flags the MPC expects at this time (``HKDMPC.contact_at(t)``) -
    stance legs get their full-FK foot position (z not zeroed), swing legs their joints.
    NaN and inf pass through (a failed measurement): the MPC flags the state it gets.
    """
    arrs = [np.asarray(a, dtype=float) for a in (com_pos, eul, omega_body, vel_world, q)]
    shapes = [(3,), (3,), (3,), (3,), (12,)]
    for a, s in zip(arrs, shapes, strict=True):
        if a.shape != s:
            raise QuadretargetError(f"measured state part has shape {a.shape} (need {s})")
    p, e, w, v, qj = arrs
    if feet_world is None:
        from quadretarget.robots.kinematics import foot_positions
        from quadretarget.spatial import rot_zyx

        R = rot_zyx(e)
        feet_world = p + (foot_positions(robot, qj) - robot.com_offset) @ R.T
    feet = np.asarray(feet_world, dtype=float).reshape(4, 3)
    c = np.asarray(contact, dtype=bool).reshape(4)
    return pack(e, p, w, v, leg_coordinates(c, feet, qj))
