"""Automatic size adaptation: the velocity, yaw-rate and height scales that carry a source
robot's motion onto a target robot of another size (the paper's "future work").

The paper sets the Laikago pace on the Mini Cheetah by hand: velocities x0.5, CoM height
truncated at 0.28 m (A1 sources: x1, no cap). :func:`adapt_size` chooses the numbers from the
two robots' registry dimensions and four statistics of the source motion
(:class:`MotionStats`). It is a pure function of those inputs (numpy + the robot registry).

Notation: ``L`` is the characteristic leg length, **thigh + calf** (``link_lengths``), not
the hip height at the registry's nominal stance: the nominal poses are conventions (A1
stands at 0.62 of full leg extension, the Mini Cheetah and Aliengo at 0.70, Laikago at
0.81), while every source in ``../shared/data/oracle`` walks with its hips 0.72-0.76 of
thigh + calf above its feet. "Extension" of a leg is the distance from its hip (thigh)
joint to its foot-sphere centre over thigh + calf, the measure the reference builder's
``max_leg_extension`` (0.95) bounds; it is evaluated with the project's IK
(:func:`~quadretarget.robots.kinematics.leg_ik`) and counted as infinite where the IK fails
or leaves the joint limits.

1. **Dynamic similarity** (``law="froude"``, the default): equal Froude number
   ``Fr = v^2 / (g L)`` gives the velocity scale ``sqrt(L_t / L_s)``. Times scale like
   ``sqrt(L / g)``, so yaw rates (like ``v / L``) scale by ``sqrt(L_s / L_t)``; the yaw-rate
   scale is tied to the chosen velocity scale, ``velocity_scale * L_s / L_t``, which keeps
   the path's turning radius geometrically similar (``R_t / R_s = L_t / L_s``) when a cap
   lowers the speed. ``law="geometric"`` instead scales velocities by ``L_t / L_s``: since the
   reference builder keeps the source's step timing, this is the speed at which the
   target's stride is the same fraction of its leg as the source's was.
2. **Reach** (the target's feasible speed): at the target's chosen CoM height, with a
   level body and the nominal footprint centred on the CoM (stance width kept), a stance
   foot sits under its nominal point at mid-stance and is ``speed * stance_duration / 2``
   behind or ahead of it at the stance's ends. The largest stride at which every leg stays
   within ``max_leg_extension`` at both ends, times ``reach_margin`` (0.8: the builder's
   foothold offsets, body roll/pitch and height oscillation use the rest), caps the
   velocity scale. Likewise the yaw rate: the body turns by ``yaw_rate * stance_duration``
   over a stance (the foot's arc about the CoM), checked together with the capped stride.
3. **Height**: geometric, the target's hips at the same fraction of its leg as the
   source's (``L_t / L_s`` times the source's hip-over-foot height, converted to CoM
   heights through each robot's hip position, CoM offset and foot radius). Capped at
   ``max_height`` = the lower of the CoM height at which the target's legs reach
   ``stand_extension`` (0.8) of thigh + calf in the nominal footprint, and
   ``1 + height_headroom`` (1.10) times the target's nominal CoM height.
   ``height_scale`` = chosen mean CoM height / the source's, so that the builder's
   ``height_scale`` multiplies the source's CoM trajectory to it and ``max_height`` clips
   only the peaks.
4. **Bounds** (clipped, and the explanation says so): ``velocity_scale`` and
   ``yaw_rate_scale`` in ``SCALE_BOUNDS`` = [0.2, 1.5]; the target's CoM height and
   ``max_height`` in ``HEIGHT_BOUNDS`` = [0.5, 1.1] times the target's nominal CoM height.

Against the paper (registry robots, g 9.81; statistics measured from the oracle roll-outs
after the 0.25 s warm-up, 30 Hz toe contacts debounced as in the paper, CoM = base height +
the registry's CoM offset; see ``tests/test_reference_scaling.py``):

- Laikago pace -> Mini Cheetah (forward 1.055 m/s, CoM 0.402 m, i.e. base 0.444 m, stance
  0.350 s, yaw 0.001 rad/s): ``v x0.88 (froude x0.88, reach allows 0.93), yaw x1.14,
  z 0.278 m (x0.69), z <= 0.281 m (+10 % over nominal)``. Stride 0.324 m of the 0.430 m
  that fits at 0.278 m, so the reach cap does not bind. The height matches the paper's
  0.28 m; the velocity scale does not: the paper's x0.5 is more conservative than dynamic
  similarity (x0.88) and than equal relative stride (``law="geometric"``: x0.77). The x0.5
  is what the README's closed-loop runs hold with; x0.88 has not been run in closed loop.
- A1 trot -> Mini Cheetah (1.229 m/s, CoM 0.292 m, stance 0.195 s, yaw 0.10 rad/s):
  ``v x0.99, yaw x1.01, z 0.264 m (x0.91), z <= 0.281 m`` (the paper: x1, no cap); the
  A1 left turn likewise (x0.99, z 0.259 m). 0.264 m is the CoM height at which the Mini
  Cheetah's own trot_02 policy walks.
- A1's own trot stands 1.17 x its registry nominal CoM height (the nominal pose is
  crouched), above ``HEIGHT_BOUNDS``: A1 -> A1 therefore caps it at 0.274 m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadretarget.robots import Robot, get_robot
from quadretarget.robots.kinematics import centred_footprint, leg_ik, nominal_com_height

__all__ = [
    "HEIGHT_BOUNDS",
    "SCALE_BOUNDS",
    "MotionStats",
    "SizeAdaptation",
    "adapt_size",
    "leg_length",
    "motion_stats",
]

SCALE_BOUNDS = (0.2, 1.5)  # velocity_scale and yaw_rate_scale
HEIGHT_BOUNDS = (0.5, 1.1)  # CoM heights, times the target's nominal CoM height
GRAVITY = 9.81  # m/s^2
_MAX_HALF_TURN = 1.0  # rad, largest half-stance body turn searched by the yaw cap
_BISECT = 24  # halvings: 2 L / 2^24 < 1e-7 m


@dataclass(frozen=True)
class MotionStats:
    """Statistics of a source motion that the size adaptation needs.

    forward_speed: m/s, mean horizontal CoM velocity along the heading (sign ignored);
    com_height: m, mean CoM height above the ground;
    stance_duration: s, mean length of the legs' complete stances (0: none);
    yaw_rate: rad/s, mean yaw rate (sign ignored).
    """

    forward_speed: float
    com_height: float
    stance_duration: float
    yaw_rate: float = 0.0

    def __post_init__(self) -> None:
        for name in ("forward_speed", "com_height", "stance_duration", "yaw_rate"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise ValueError(f"motion statistic {name} must be finite, got {v}")
        if self.com_height <= 0:
            raise ValueError(f"motion statistic com_height must be positive, got {self.com_height}")
        if self.stance_duration < 0:
            raise ValueError(f"motion statistic stance_duration must be >= 0, got {self.stance_duration}")


@dataclass(frozen=True)
class SizeAdaptation:
    """What :func:`adapt_size` chose, and why. Scales are dimensionless, heights in m.

    velocity_scale, yaw_rate_scale, height_scale, max_height: the numbers for the reference
    builder (:meth:`as_options` gives the first, third and fourth by their option names);
    com_height: the target's mean CoM height they give (``height_scale * source``);
    law: "froude" or "geometric"; leg_length_source / leg_length_target: thigh + calf, m;
    froude_number: the source's ``v^2 / (g L_s)``; froude_number_target: the target's at
    the chosen speed;
    similarity_velocity_scale / similarity_yaw_rate_scale: what the law alone gives;
    reach_velocity_scale / reach_yaw_rate_scale: the caps from the target's reach (at most
    the upper scale bound: a cap that never binds reads as that bound);
    geometric_com_height: the height the leg-extension similarity gives; knee_max_height:
    the CoM height at ``stand_extension``; stride_target: m, the target's stride
    (speed x stance duration) at the chosen scale; max_stride: m, the largest stride that
    fits (before the margin);
    limits: which limits bound, any of "reach", "yaw reach", "height cap",
    "clip velocity", "clip yaw", "clip height", "clip max height";
    explanation: one line for a report.
    """

    source: str
    target: str
    velocity_scale: float
    yaw_rate_scale: float
    height_scale: float
    max_height: float
    com_height: float
    law: str
    leg_length_source: float
    leg_length_target: float
    froude_number: float
    froude_number_target: float
    similarity_velocity_scale: float
    similarity_yaw_rate_scale: float
    reach_velocity_scale: float
    reach_yaw_rate_scale: float
    geometric_com_height: float
    knee_max_height: float
    stride_target: float
    max_stride: float
    limits: tuple[str, ...]
    explanation: str

    def as_options(self) -> dict[str, float]:
        """The reference builder's option names -> values (``RolloutReferenceOptions``)."""
        return {
            "velocity_scale": self.velocity_scale,
            "height_scale": self.height_scale,
            "max_height": self.max_height,
        }


def leg_length(robot: Robot) -> float:
    """Characteristic leg length ``L`` of ``robot``: thigh + calf, m."""
    return float(robot.link_lengths["thigh"] + robot.link_lengths["calf"])


def _extension(robot: Robot, leg: int, p_base: np.ndarray) -> float:
    """Hip-to-foot distance over thigh + calf for the foot of ``leg`` at ``p_base`` [3]
    (base frame); inf where the IK fails or leaves the joint limits."""
    try:
        q = leg_ik(robot, leg, p_base)
    except Exception:  # QuadretargetError: out of reach
        return float("inf")
    s = slice(3 * leg, 3 * leg + 3)
    if np.any(q < robot.joint_lower[s] - 1e-9) or np.any(q > robot.joint_upper[s] + 1e-9):
        return float("inf")
    l1, l2 = robot.link_lengths["thigh"], robot.link_lengths["calf"]
    d = np.sqrt(max(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(q[2]), 0.0))
    return float(d / (l1 + l2))


def _max_extension(robot: Robot, z_com: float, half_stride: float = 0.0, half_turn: float = 0.0,
                   stop_above: float = np.inf) -> float:
    """Largest leg extension over the four legs and the two ends of a stance (returned as
    soon as one exceeds ``stop_above``).

    Level body, CoM at ``z_com``; each foot on the ground under its nominal point of the
    centred footprint at mid-stance; at the stance's ends the body has moved
    ``+-half_stride`` m along its heading and turned ``+-half_turn`` rad (both signs of the
    turn are checked)."""
    feet = centred_footprint(robot)
    worst = 0.0
    turns = (half_turn, -half_turn) if half_turn else (0.0,)
    for leg in range(4):
        f0 = feet[leg, :2]
        for sign in (1.0, -1.0):
            d = np.array([sign * half_stride, 0.0])
            for turn in turns:
                psi = sign * turn
                c, s = np.cos(psi), np.sin(psi)
                rel = np.array([[c, s], [-s, c]]) @ (f0 - d)  # R(-psi) (f0 - d)
                p = np.array([rel[0], rel[1], robot.foot_radius - z_com]) + robot.com_offset
                worst = max(worst, _extension(robot, leg, p))
                if worst > stop_above:
                    return worst
    return worst


def _largest(fits, hi: float) -> float:
    """Largest x in [0, hi] with fits(x), fits monotone (True then False); 0 if none."""
    if fits(hi):
        return hi
    if not fits(0.0):
        return 0.0
    a, b = 0.0, hi
    for _ in range(_BISECT):
        m = 0.5 * (a + b)
        if fits(m):
            a = m
        else:
            b = m
    return a


def _height_at_extension(robot: Robot, extension: float) -> float:
    """Largest CoM height (m) at which the standing legs (nominal footprint, level body)
    extend at most ``extension`` of thigh + calf."""
    z_nom = nominal_com_height(robot)
    hi = 2.0 * leg_length(robot) + robot.foot_radius + abs(float(robot.com_offset[2]))

    def fits(z: float) -> bool:
        e = _max_extension(robot, z, stop_above=extension)
        # below the nominal stance, an IK failure is a leg folded past its joint limits
        return e <= extension or (z < z_nom and not np.isfinite(e))

    return _largest(fits, hi)


def _fmt(x: float) -> str:
    return f"{x:.2f}"


def _check_args(law: str, gravity: float, height_headroom: float, **fractions: float) -> None:
    if law not in ("froude", "geometric"):
        raise ValueError(f"size adaptation law must be 'froude' or 'geometric', got {law!r}")
    for name, v in fractions.items():
        if not (np.isfinite(v) and 0 < v <= 1):
            raise ValueError(f"{name} must be in (0, 1], got {v}")
    if not (np.isfinite(height_headroom) and height_headroom >= 0):
        raise ValueError(f"height_headroom must be >= 0, got {height_headroom}")
    if not (np.isfinite(gravity) and gravity > 0):
        raise ValueError(f"gravity must be positive, got {gravity}")


def _choose_height(src: Robot, tgt: Robot, z_src: float, stand_extension: float, headroom: float,
                   limits: list[str]) -> tuple[float, float, float, float, str]:
    """(target mean CoM height, max_height, geometric height, knee height, why the cap)."""
    z_nom = nominal_com_height(tgt)
    z_lo, z_hi = HEIGHT_BOUNDS[0] * z_nom, HEIGHT_BOUNDS[1] * z_nom
    ext_s = _max_extension(src, z_src)
    if np.isfinite(ext_s):
        z_geo = _height_at_extension(tgt, ext_s)
    else:  # the source's own legs cannot reach: plain geometric scaling of the CoM height
        z_geo = leg_length(tgt) / leg_length(src) * z_src
    z_knee = _height_at_extension(tgt, stand_extension)
    z_ceiling = (1.0 + headroom) * z_nom
    max_h = min(z_knee, z_ceiling)
    if z_knee <= z_ceiling:
        why = f"knees at {stand_extension:.2f}"
    else:
        why = f"+{100 * headroom:.0f} % over nominal"
    if not z_lo <= max_h <= z_hi:
        limits.append("clip max height")
        max_h = float(np.clip(max_h, z_lo, z_hi))
    z_t = z_geo
    if z_t > max_h:
        limits.append("height cap")
        z_t = max_h
    if z_t < z_lo:
        limits.append("clip height")
        z_t = z_lo
    return z_t, max_h, z_geo, z_knee, why


def _cap(sim: float, reach: float, reach_label: str, clip_label: str, limits: list[str]) -> float:
    """min(similarity, reach cap), clipped to SCALE_BOUNDS; appends what bound to ``limits``."""
    x = min(sim, reach)
    if reach < sim:
        limits.append(reach_label)
    if not SCALE_BOUNDS[0] <= x <= SCALE_BOUNDS[1]:
        limits.append(clip_label)
        x = float(np.clip(x, *SCALE_BOUNDS))
    return x


def _explain(law: str, c_sim: float, c_reach: float, c: float, y: float, y_reach: float, z_t: float,
             hs: float, z_geo: float, max_h: float, cap_why: str, limits: list[str]) -> str:
    lo_s, hi_s = SCALE_BOUNDS
    why = [f"{law} x{_fmt(c_sim)}"]
    if "reach" in limits:
        why.append(f"capped by reach at {_fmt(c_reach)}")
    else:
        why.append(f"reach allows {_fmt(c_reach)}" if c_reach < hi_s else f"reach allows >= {hi_s:g}")
    if "clip velocity" in limits:
        why.append(f"clipped to [{lo_s:g}, {hi_s:g}]")
    text = f"v x{_fmt(c)} ({', '.join(why)}), yaw x{_fmt(y)}"
    if "yaw reach" in limits:
        text += f" (capped by reach at {_fmt(y_reach)})"
    if "clip yaw" in limits:
        text += " (clipped)"
    text += f", z {z_t:.3f} m (x{_fmt(hs)}"
    if "height cap" in limits:
        text += f", geometric {z_geo:.3f} capped"
    if "clip height" in limits:
        text += ", clipped up"
    text += f"), z <= {max_h:.3f} m ({cap_why}"
    return text + (", clipped)" if "clip max height" in limits else ")")


def adapt_size(
    source: Robot | str,
    target: Robot | str,
    stats: MotionStats,
    *,
    law: str = "froude",
    max_leg_extension: float = 0.95,
    reach_margin: float = 0.8,
    stand_extension: float = 0.8,
    height_headroom: float = 0.10,
    gravity: float = GRAVITY,
) -> SizeAdaptation:
    """Velocity, yaw-rate and height scales for ``source``'s motion on ``target``.

    source, target: robots or registry names; stats: the source motion's statistics;
    law: "froude" (equal Froude number) or "geometric" (equal relative stride at the
    source's timing); max_leg_extension: hip-to-foot distance / (thigh + calf) allowed at
    a stance's ends (the reference builder's); reach_margin: fraction of the largest
    feasible stride (and body turn per stance) used; stand_extension: leg extension that
    defines ``knee_max_height``; height_headroom: ``max_height`` at most
    ``1 + height_headroom`` times the target's nominal CoM height. See the module docstring.
    Raises ValueError on a bad argument.
    """
    src = get_robot(source) if isinstance(source, str) else source
    tgt = get_robot(target) if isinstance(target, str) else target
    _check_args(law, gravity, height_headroom, max_leg_extension=max_leg_extension,
                reach_margin=reach_margin, stand_extension=stand_extension)
    hi_s = SCALE_BOUNDS[1]
    l_s, l_t = leg_length(src), leg_length(tgt)
    ratio = l_t / l_s
    v_s, w_s, t_st = abs(stats.forward_speed), abs(stats.yaw_rate), stats.stance_duration
    limits: list[str] = []

    z_t, max_h, z_geo, z_knee, cap_why = _choose_height(
        src, tgt, stats.com_height, stand_extension, height_headroom, limits)

    # velocity: similarity, capped by the stride the target reaches at z_t
    c_sim = float(np.sqrt(ratio)) if law == "froude" else float(ratio)
    half_max = _largest(
        lambda h: _max_extension(tgt, z_t, h, stop_above=max_leg_extension) <= max_leg_extension, 2.0 * l_t
    )
    max_stride = 2.0 * half_max
    c_reach = min(reach_margin * max_stride / (v_s * t_st), hi_s) if v_s * t_st > 0 else hi_s
    c = _cap(c_sim, c_reach, "reach", "clip velocity", limits)

    # yaw rate: tied to the velocity scale (similar turning radius), capped by the foot's arc
    half_stride = 0.5 * c * v_s * t_st
    if w_s * t_st > 0:
        turn_max = _largest(
            lambda a: _max_extension(tgt, z_t, half_stride, a, max_leg_extension) <= max_leg_extension,
            _MAX_HALF_TURN,
        )
        y_reach = min(reach_margin * 2.0 * turn_max / (w_s * t_st), hi_s)
    else:
        y_reach = hi_s
    y = _cap(c / ratio, y_reach, "yaw reach", "clip yaw", limits)

    hs = z_t / stats.com_height
    out = SizeAdaptation(
        source=src.name, target=tgt.name,
        velocity_scale=float(c), yaw_rate_scale=float(y), height_scale=float(hs),
        max_height=float(max_h), com_height=float(z_t), law=law,
        leg_length_source=l_s, leg_length_target=l_t,
        froude_number=float(v_s * v_s / (gravity * l_s)),
        froude_number_target=float((c * v_s) ** 2 / (gravity * l_t)),
        similarity_velocity_scale=c_sim, similarity_yaw_rate_scale=float(c_sim / ratio),
        reach_velocity_scale=float(c_reach), reach_yaw_rate_scale=float(y_reach),
        geometric_com_height=float(z_geo), knee_max_height=float(z_knee),
        stride_target=float(c * v_s * t_st), max_stride=float(max_stride),
        limits=tuple(limits),
        explanation=_explain(law, c_sim, c_reach, c, y, y_reach, z_t, hs, z_geo, max_h, cap_why, limits),
    )
    for name in ("velocity_scale", "yaw_rate_scale", "height_scale", "max_height", "com_height"):
        if not np.isfinite(getattr(out, name)):  # pragma: no cover - guarded above
            raise ValueError(f"size adaptation {src.name} -> {tgt.name}: {name} is not finite")
    return out


def motion_stats(
    time: np.ndarray, com: np.ndarray, yaw: np.ndarray, contacts: np.ndarray,
    com_vel: np.ndarray | None = None,
) -> MotionStats:
    """:class:`MotionStats` of a recorded motion.

    time [T] s (increasing); com [T,3] m world CoM; yaw [T] rad heading; contacts [T,4]
    bool stance flags (debounce them first); com_vel [T,3] m/s (default: finite
    differences of ``com``). Stances cut by the start or end of the record are not counted;
    the stance duration of a run of flags is its sample count times the mean sample step.
    """
    t = np.asarray(time, dtype=float)
    p = np.asarray(com, dtype=float)
    psi = np.unwrap(np.asarray(yaw, dtype=float))
    c = np.asarray(contacts, dtype=bool)
    n = t.shape[0]
    if n < 2 or p.shape != (n, 3) or psi.shape != (n,) or c.shape != (n, 4):
        raise ValueError(
            f"motion_stats: time [T>=2], com [T,3], yaw [T], contacts [T,4]; got {t.shape}, "
            f"{p.shape}, {psi.shape}, {c.shape}"
        )
    v = np.gradient(p, t, axis=0) if com_vel is None else np.asarray(com_vel, dtype=float)
    fwd = v[:, 0] * np.cos(psi) + v[:, 1] * np.sin(psi)
    dt = float((t[-1] - t[0]) / (n - 1))
    stances = []
    for leg in range(4):
        edges = np.diff(np.concatenate([[0], c[:, leg].astype(int), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        keep = (starts > 0) & (ends < n)
        stances.extend((ends[keep] - starts[keep]) * dt)
    return MotionStats(
        forward_speed=float(abs(fwd.mean())),
        com_height=float(p[:, 2].mean()),
        stance_duration=float(np.mean(stances)) if stances else 0.0,
        yaw_rate=float(abs((psi[-1] - psi[0]) / (t[-1] - t[0]))),
    )
