"""Fall detector: tilt, base height and non-foot ground contact."""

from __future__ import annotations

import math

from quadretarget.control.settings import FallSettings
from quadretarget.sim import SimState


def detect_fall(
    state: SimState, nominal_height: float, settings: FallSettings, check_height: bool = True,
    check_contact: bool = True,
) -> str | None:
    """Why the robot has fallen, or None.

    ``state.eul`` = [yaw, pitch, roll] rad; ``nominal_height`` m, the standing base height;
    ``check_height`` False during the stand-up, which starts below the height threshold;
    ``check_contact`` False while it rises from its crouch, where a robot's lower legs
    may rest on the ground beside its feet (the Go2's shins, a robot whose knees bend
    forward).
    """
    tilt = math.radians(settings.max_tilt_deg)
    if abs(state.eul[2]) > tilt:
        return f"roll {math.degrees(state.eul[2]):.0f} deg beyond {settings.max_tilt_deg:g}"
    if abs(state.eul[1]) > tilt:
        return f"pitch {math.degrees(state.eul[1]):.0f} deg beyond {settings.max_tilt_deg:g}"
    if check_height and state.base_pos[2] < settings.min_height_ratio * nominal_height:
        return (
            f"base height {state.base_pos[2]:.3f} m below"
            f" {settings.min_height_ratio:g} x nominal {nominal_height:.3f} m"
        )
    if settings.body_contact and check_contact and state.body_contact:
        return "a non-foot body touches the ground"
    return None
