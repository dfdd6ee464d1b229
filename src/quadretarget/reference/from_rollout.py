"""A policy roll-out (:class:`quadretarget.core.rollout.Rollout`) as a :class:`Reference`
for a target robot, made trackable by the MPC from a standing start.

Timeline. The reference begins with a **lead-in**: for ``stand_time`` (default 0.5 s) the
target stands still on four feet at its nominal footprint, centred on the CoM (as the
built-in gaits of :mod:`quadretarget.reference.gait` do), at its nominal CoM height, yaw 0.
At reference time ``T_lead = stand_time`` (rounded to the step) the roll-out's contact
schedule takes over at a phase boundary of the source schedule, ``source_start`` (the
first boundary at or after ``start_time`` whose next phase has at least ``min_support``
stance legs and lasts at least ``min_phase``): reference time ``t >= T_lead`` is roll-out
time ``source_start + (t - T_lead)``. Over the next ``blend_time`` (default 0.75 s) the
source's motion is blended in by a smoothstep weight ``w`` (0 -> 1): horizontal CoM
velocity and yaw rate are ``w`` times the source's, positions and yaw are the integrals of
the weighted source increments (so they stay consistent with the velocities), roll,
pitch, CoM height and the swing joint angles blend from the standing values to the
source's, and foothold offsets (see below) are scaled by ``w``. The metrics compare the
robot with the whole reference, the lead-in included; :class:`RolloutReferenceInfo`
gives the clock mapping (``rollout_time_offset``) for pictures of the source.

Steps, all in the conventions of :mod:`quadretarget.reference.types`:

1. Contacts: the roll-out's per-step raw toe contacts, debounced (paper: window 5,
   threshold 0.5). With ``substep_timing`` (default) each debounced touchdown and
   lift-off is placed at the 1 kHz raw contact change inside the policy step where it
   happened (the 30 Hz flags alone quantize every phase to 33 ms, turning a 7 ms offset
   between the two legs of a trot pair into a 33 ms single-leg phase). Where the debounced
   flags leave fewer than two legs down, the raw 1 kHz contacts held at least
   ``min_phase`` are stances again (:func:`restore_dropped_stances`: the debounce's window
   is longer than a fast hop's stance). The flags are then sampled at the reference nodes
   (node intervals' midpoints).
2. Schedule clean-up (``min_phase``, default the MPC preset's ``min_phase_nodes`` node
   steps, 2 x 0.011 s; ``dt`` likewise its node step): per leg, swing gaps and
   stances shorter than ``min_phase`` (double taps and grazes that survive the debounce)
   are removed; then every phase of the combined schedule shorter than ``min_phase``
   (two legs' transitions a node apart) takes the flags of the neighbouring phase with
   more stance legs (the earlier one on a tie), i.e. the two transitions are snapped
   together on the side of more support; so does every one-leg phase up to
   ``max_single_stance`` long next to a phase with more legs (one between two flights is
   a hop's stance: it stays).
3. Body state: Euler angles and body angular velocity as the source did them; CoM height
   scaled by ``height_scale`` (default: the target's nominal CoM height over the
   source's, both from the robot registry) and capped at ``max_height``; horizontal CoM
   velocity and displacement scaled by ``velocity_scale``; everything expressed in the
   source's heading frame at ``source_start`` (reference yaw 0, x = y = 0 at the stand).
   With ``level_body`` (experimental, off by default), as the authors' post-processing of their A1 trot did
   (roll, pitch, lateral and vertical velocity zeroed): the body is kept level, moves
   along its heading at the source's (scaled) forward speed and at one CoM height (the
   source's mean, scaled and capped); the roll, pitch, sway and bounce that the source
   robot's own dynamics made are not asked of the target. Yaw follows the source.
4. Swing joint angles: the source's canonical angles are the target's canonical angles
   (same convention for every robot), clipped to the target's joint limits.
5. Stance footholds: each stance's source foothold (mean toe centre over its samples) as a
   horizontal offset, in the source's heading frame at mid-stance, from the source's
   nominal foot (nominal footprint centred on its CoM, moved with the body), its fore-aft
   part scaled by ``velocity_scale`` (a slower gait takes shorter strides, not a wider or
   narrower stance: the lateral part is kept) and both by the blend weight, placed at the
   target's nominal foot
   (footprint centred on the CoM) at mid-stance, on the ground (sphere centre at
   z = foot_radius), held fixed over the stance; the stand's feet stay where they stood.
   Reachability: at the first, middle and last node of each stance the foot, in the base
   frame, must be solvable by :func:`~quadretarget.robots.kinematics.leg_ik` within the
   joint limits with the hip-to-foot distance at most ``max_leg_extension`` of
   thigh + calf; otherwise the foothold is pulled toward the nominal foot (bisection)
   until it is. ``foot_rel`` = foothold - CoM. In swing, ``foot_rel`` follows the
   target's FK of the swing angles.

The defaults quoted above are those of the preset ``presets/reference_default.yaml``
(:func:`reference_options`), the only place they are written. ``level_body`` is
experimental and off. The paper's Laikago pace on the Mini Cheetah: ``velocity_scale=0.5,
height_scale=1.0, max_height=0.28`` (velocities halved, the height truncated at 0.28 m,
not scaled).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from quadretarget.config import load_preset
from quadretarget.core.contacts import debounce
from quadretarget.core.reference import Reference
from quadretarget.core.rollout import Rollout
from quadretarget.core.schedule import ContactSchedule, node_timing, true_runs
from quadretarget.errors import QuadretargetError
from quadretarget.reference.apart import ApartStats, keep_apart
from quadretarget.reference.balance import WEIGHT_SHIFT, balance_lead_in
from quadretarget.reference.checks import leg_extension
from quadretarget.reference.leadout import add_lead_out, smoothstep
from quadretarget.reference.scaling import adapt_size, leg_length, motion_stats
from quadretarget.reference.slip import Slip, detect_slips, limit_slip_yaw, slipping, turn_velocity
from quadretarget.robots import Robot, get_robot
from quadretarget.robots.kinematics import (
    centred_footprint,
    foot_position,
    nominal_com_height,
)
from quadretarget.spatial import rot2, rot_zyx

AUTO = "auto"  # velocity_scale / max_height chosen by the automatic size adaptation
STANCE_WIDTHS = ("target", "source")  # RolloutReferenceOptions.stance_width
PRESET = "reference_default"


@dataclass(frozen=True)
class RolloutReferenceOptions:
    """How a roll-out becomes a reference; see the module docstring.

    No defaults here: the values come from the preset ``presets/reference_default.yaml``
    (:func:`reference_options`), the one place they are written.

    mpc_preset: the MPC preset the reference is built for. dt: s, reference step (None:
    the MPC preset's node step). start_time: s of the roll-out dropped at the start (warm-up).
    velocity_scale: on horizontal CoM velocity and stride. height_scale: on the CoM height
    (None: target nominal CoM height / source's). max_height: m, cap on the CoM height
    (None: none). debounce_window: policy steps; debounce_threshold: on their mean.
    stand_time: s, lead-in on four feet (0: none). blend_time: s, source motion blended in
    after the stand (0: a step). min_support: stance legs in the first source phase.
    substep_timing: transitions timed by the 1 kHz raw contacts. restore_stances: with it,
    the 1 kHz contacts the debounce dropped where fewer than two legs stand are stances
    again (:func:`restore_dropped_stances`). min_phase: s, shorter
    phases are merged (0: no clean-up; None: the MPC preset's ``min_phase_nodes`` node
    steps). dt and min_phase are resolved on construction: the options hold numbers.
    max_leg_extension: hip-to-foot distance / (thigh + calf) in stance.
    max_single_stance: s, one-leg phases up to this long join the
    neighbour with more stance legs. blend_out_time: s, the motion blended out before
    the final stand; end_stand_time: s, the final four-leg stand held (0: no lead-out;
    :mod:`.leadout`). balance_time: s after the blend over which the lead-in's horizontal
    CoM is made balanceable and joins the reference's (0: not; :mod:`.balance`).
    level_body: experimental (off), the authors' post-processing: no roll/pitch, sway or
    bounce. stance_width: how far apart the target's stance feet are sideways: ``target``,
    its own nominal footprint (plus the source's lateral deviations from the source's);
    ``source``, the source's, scaled by the height scale (the support lines stand where
    they stood under the source's CoM, relative to its height: a pace's sway is then the
    one the target can balance).
    """

    mpc_preset: str
    dt: float  # None on input: the MPC preset's (resolved in __post_init__)
    start_time: float
    velocity_scale: float | str
    time_scale: float | str
    height_scale: float | None
    max_height: float | str | None
    debounce_window: int
    debounce_threshold: float
    stand_time: float
    blend_time: float
    min_support: int
    substep_timing: bool
    restore_stances: bool
    min_phase: float  # None on input: the MPC preset's (resolved in __post_init__)
    max_leg_extension: float
    max_single_stance: float
    blend_out_time: float
    end_stand_time: float
    balance_time: float
    level_body: bool
    leg_gap: float | None
    slip_speed: float | None
    slip_yaw_rate: float | None
    stance_width: str

    def __post_init__(self) -> None:
        if self.stance_width not in STANCE_WIDTHS:
            raise QuadretargetError(f"stance width must be one of {', '.join(STANCE_WIDTHS)},"
                                    f" got {self.stance_width!r}")
        if self.dt is None or self.min_phase is None:
            timing = node_timing(self.mpc_preset)
            if self.dt is None:
                object.__setattr__(self, "dt", timing.dt)
            if self.min_phase is None:
                object.__setattr__(self, "min_phase", timing.min_phase_nodes * self.dt)
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise QuadretargetError(f"reference dt must be positive, got {self.dt}")
        if not _auto_or_positive(self.time_scale):
            raise QuadretargetError(f"time scale must be 'auto' or positive, got {self.time_scale!r}")
        if not _auto_or_positive(self.velocity_scale):
            raise QuadretargetError(f"velocity scale must be 'auto' or positive, got {self.velocity_scale!r}")
        if self.height_scale is not None and not (np.isfinite(self.height_scale) and self.height_scale > 0):
            raise QuadretargetError(f"height scale must be positive, got {self.height_scale}")
        if self.max_height is not None and not _auto_or_positive(self.max_height):
            raise QuadretargetError(f"max height must be 'auto' or positive, got {self.max_height!r}")
        if not (np.isfinite(self.start_time) and self.start_time >= 0):
            raise QuadretargetError(f"start time must be >= 0, got {self.start_time}")
        for name in ("stand_time", "blend_time", "min_phase", "blend_out_time", "end_stand_time",
                     "balance_time"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise QuadretargetError(f"{name.replace('_', ' ')} must be >= 0, got {v}")
        if int(self.min_support) != self.min_support or not 0 <= self.min_support <= 4:
            raise QuadretargetError(f"min support must be 0..4 stance legs, got {self.min_support}")
        if not (np.isfinite(self.max_leg_extension) and 0 < self.max_leg_extension <= 1):
            raise QuadretargetError(f"max leg extension must be in (0, 1], got {self.max_leg_extension}")
        self._check_legs()

    def _check_legs(self) -> None:
        """The legs' gap (a share in (0, 1)) and the slip's speed and yaw rate (positive),
        each or none."""
        if self.leg_gap is not None and not (np.isfinite(self.leg_gap) and 0 < self.leg_gap < 1):
            raise QuadretargetError(f"leg gap must be in (0, 1) or none, got {self.leg_gap}")
        for name in ("slip_speed", "slip_yaw_rate"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v > 0):
                raise QuadretargetError(f"{name.replace('_', ' ')} must be positive or none, got {v}")


def _auto_or_positive(v: object) -> bool:
    if isinstance(v, str):
        return v == AUTO
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v) and v > 0)


def reference_options(
    options: RolloutReferenceOptions | None = None, **overrides: object
) -> RolloutReferenceOptions:
    """``options`` (None: the preset ``reference_default``) with the fields in
    ``overrides`` replaced; an unknown field is an error."""
    from dataclasses import replace

    opts = options if options is not None else load_preset(RolloutReferenceOptions, PRESET)
    if overrides:
        try:
            opts = replace(opts, **overrides)  # type: ignore[arg-type]
        except TypeError as exc:
            raise QuadretargetError(f"unknown reference option: {exc}") from None
    return opts


@dataclass(frozen=True)
class RolloutReferenceInfo:
    """What :func:`from_rollout_info` did besides the reference.

    lead_time: s, reference time at which the source motion starts (the stand's length);
    source_start: s, the roll-out time shown at reference time ``lead_time``;
    rollout_time_offset: roll-out time = reference time + this (for t >= lead_time) when
    time_scale is 1; in general roll-out time = source_start + (t - lead_time) / time_scale;
    blend_time: s; schedule_before / schedule_after: :func:`schedule_stats` of the gait part
    (t >= lead_time) from the 30 Hz debounced flags alone / after timing and clean-up;
    footholds: number of stances with a foothold from the source; footholds_clipped: how
    many of them were pulled in to stay within reach."""

    lead_time: float
    source_start: float
    rollout_time_offset: float
    blend_time: float
    schedule_before: dict = field(default_factory=dict)
    schedule_after: dict = field(default_factory=dict)
    footholds: int = 0
    footholds_clipped: int = 0
    velocity_scale: float = 1.0
    time_scale: float = 1.0
    height_scale: float = 1.0
    max_height: float | None = None
    size_adaptation: str = ""
    apart: ApartStats = field(default_factory=ApartStats)
    slips: tuple[Slip, ...] = ()






def schedule_stats(contact: np.ndarray, dt: float, min_phase: float) -> dict:
    """Share of nodes with 0..4 stance legs, phase count, the three shortest phases (s) and
    the number of phases shorter than ``min_phase`` (s), of flags (T,4) at step ``dt``."""
    c = np.asarray(contact, dtype=bool)
    if len(c) == 0:
        return {"nodes": 0, "share_stance_legs": [0.0] * 5, "phases": 0, "shortest_s": [],
                "phases_below_min": 0}
    n = c.sum(axis=1)
    change = np.flatnonzero(np.any(c[1:] != c[:-1], axis=1)) + 1
    lengths = np.diff(np.concatenate([[0], change, [len(c)]]))
    return {
        "nodes": int(len(c)),
        "share_stance_legs": [round(float(np.mean(n == k)), 4) for k in range(5)],
        "phases": int(len(lengths)),
        "shortest_s": [round(float(v * dt), 4) for v in np.sort(lengths)[:3]],
        "phases_below_min": int(np.sum(lengths * dt < min_phase - 1e-9)),
    }




def _interp(t_new: np.ndarray, t: np.ndarray, a: np.ndarray) -> np.ndarray:
    flat = a.reshape(len(t), -1)
    out = np.stack([np.interp(t_new, t, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return out.reshape((len(t_new),) + a.shape[1:])


def stance_intervals(ro, idx: np.ndarray, contact_src: np.ndarray, substep: bool) -> list[list]:
    """Per leg, the debounced stances of the kept samples ``idx`` as [t_down, t_up) in
    roll-out time, s; with ``substep`` each transition inside the record is moved to the
    last change of the 1 kHz raw contact within its policy step."""
    t = ro.time[idx]
    dt = float(ro.dt)
    rep = int(round(dt / ro.sub_dt)) if ro.sub_dt > 0 else 0
    sub_ok = substep and rep > 0 and len(ro.sub_contact) == ro.steps * rep

    def refine(k: int, leg: int, value: bool) -> float:
        """Time of the change of ``leg`` to ``value`` seen at roll-out step k."""
        step = int(idx[k])
        if not sub_ok or step == 0:
            return float(t[k])
        w = ro.sub_contact[(step - 1) * rep : step * rep, leg]
        other = np.flatnonzero(w != value)
        j = int(other[-1]) + 1 if len(other) else 0
        return float(ro.sub_time[(step - 1) * rep + j] - 0.5 * ro.sub_dt)

    out = []
    for leg in range(4):
        legs = []
        for i0, i1 in true_runs(contact_src[:, leg]):
            t0 = float(t[0]) if i0 == 0 else refine(i0, leg, True)
            t1 = float(t[-1] + dt) if i1 >= len(t) else refine(i1, leg, False)
            legs.append([t0, max(t1, t0)])
        out.append(legs)
    return out


def restore_dropped_stances(ro, intervals: list[list], t_lo: float, t_hi: float,
                            min_phase: float) -> tuple[list[list], int]:
    """``intervals`` (per leg [t_down, t_up) s, :func:`stance_intervals`) with every raw
    1 kHz contact run of at least ``min_phase`` s that falls where the debounced flags have
    fewer than two legs in stance (a flight or one foot) within [t_lo, t_hi] added as a
    stance; and how many were added.

    The debounce's look-ahead (5 policy steps, 165 ms) is longer than a fast gait's stance:
    the A1 pace_03 policy hops at 7.5 Hz (66 ms on the ground, 66 ms in the air), and the
    debounce dropped whole stances, leaving "flights" of up to 0.36 s in which the source's
    CoM moved 2 cm (a ballistic 0.36 s flight rises 16 cm) and one-foot hops where the
    source stood on three (debounced: 6.7 % of the time on three feet, 16 % on one; the
    1 kHz contacts: 32 % and 10 %). A flight or a one-foot balance the source did not make
    is one no target can; a contact held that long is not chatter. Without the 1 kHz record
    (``sub_contact``) the intervals come back unchanged."""
    rep = int(round(ro.dt / ro.sub_dt)) if ro.sub_dt > 0 else 0
    if rep <= 0 or len(ro.sub_contact) != ro.steps * rep or min_phase <= 0:
        return intervals, 0
    mid = np.asarray(ro.sub_time, dtype=float) - 0.5 * ro.sub_dt  # each sub-step's middle
    inside = (mid >= t_lo) & (mid < t_hi)
    weak = inside & (_flags_at(intervals, mid).sum(axis=1) < 2)
    if not weak.any():
        return intervals, 0
    need = int(np.ceil(min_phase / ro.sub_dt - 1e-9))
    out = [list(map(list, ivs)) for ivs in intervals]
    added = 0
    for leg in range(4):
        for j0, j1 in true_runs(weak & np.asarray(ro.sub_contact[:, leg], dtype=bool)):
            if j1 - j0 >= need:
                out[leg].append([float(mid[j0] - 0.5 * ro.sub_dt), float(mid[j1 - 1] + 0.5 * ro.sub_dt)])
                added += 1
        out[leg].sort()
    return out, added


def _flags_at(intervals: list[list], tau: np.ndarray) -> np.ndarray:
    c = np.zeros((len(tau), 4), dtype=bool)
    for leg, ivs in enumerate(intervals):
        for t0, t1 in ivs:
            c[:, leg] |= (tau >= t0) & (tau < t1)
    return c


def clean_schedule(contact: np.ndarray, min_nodes: int, first: int = 0,
                   single_nodes: int = 0) -> np.ndarray:
    """Flags (T,4) with no run shorter than ``min_nodes`` from node ``first`` on (see the
    module docstring, step 2); nodes before ``first`` are kept."""
    c = np.array(contact, dtype=bool)
    if (min_nodes < 2 and single_nodes < 1) or len(c) - first < 2:
        return c
    n = len(c)
    # per leg: fill short swing gaps, then drop short stances (interior runs only)
    for leg in range(4):
        for value in (False, True):
            x = c[:, leg]
            for i0, i1 in true_runs(x == value):
                if i1 - i0 < min_nodes and i0 > first and i1 < n:
                    x[i0:i1] = not value
    # combined: snap near-simultaneous transitions of different legs together
    while True:
        change = np.flatnonzero(np.any(c[1:] != c[:-1], axis=1)) + 1
        bounds = np.concatenate([[0], change, [n]])
        lengths = np.diff(bounds)
        legs = np.array([c[b].sum() for b in bounds[:-1]])
        cand = [i for i in range(len(lengths)) if bounds[i] >= first and 0 < i < len(lengths) - 1
                and (lengths[i] < min_nodes or (legs[i] == 1 and lengths[i] <= single_nodes
                                                and max(legs[i - 1], legs[i + 1]) > 1))]
        if not cand:
            return c
        i = min(cand, key=lambda j: (lengths[j], j))
        prev, nxt = c[bounds[i - 1]], c[bounds[i + 1]]
        more = nxt if nxt.sum() > prev.sum() else prev
        c[bounds[i] : bounds[i + 1]] = more


def _choose_start(intervals: list[list], t_lo: float, t_hi: float, min_support: int,
                  min_phase: float) -> float:
    """First source phase boundary in [t_lo, t_hi) after which the flags have at least
    ``min_support`` stance legs for at least ``min_phase`` (t_lo itself if none)."""
    edges = sorted({t for ivs in intervals for iv in ivs for t in iv if t_lo - 1e-12 <= t < t_hi})
    cand = [t_lo] + edges
    probe = max(min_phase, 1e-6)
    for t0 in cand:
        span = np.linspace(t0 + 1e-9, t0 + probe, 8)
        f = _flags_at(intervals, span)
        if np.all(f.sum(axis=1) >= min_support) and np.all(f == f[0]):
            return float(t0)
    return float(t_lo)


def _reach_ok(tgt: Robot, leg: int, p_base: np.ndarray, max_ext: float) -> bool:
    e = leg_extension(tgt, leg, p_base)
    return e is not None and e <= max_ext + 1e-12


def from_rollout(
    rollout,
    target: Robot | str = "mini_cheetah",
    options: RolloutReferenceOptions | None = None,
    **overrides,
) -> Reference:
    """Reference for ``target`` from a roll-out (a :class:`Rollout`, its ``.npz`` or its
    directory). ``overrides`` are fields of :class:`RolloutReferenceOptions`."""
    return from_rollout_info(rollout, target, options, **overrides)[0]


def _level(pos, vel, eul, omega, w, dw, z_stand, n_lead, dt) -> None:
    """In place: the body level (roll = pitch = 0), moving along its heading at the forward
    speed (no lateral velocity in the heading frame), at one CoM height (the mean over the
    source motion; no vertical velocity but the blend's): what the authors' post-processing
    did to their A1 trot reference (shared/facts/hkd-mpc.md, reference format)."""
    yaw = eul[:, 0]
    cy, sy = np.cos(yaw), np.sin(yaw)
    forward = cy * vel[:, 0] + sy * vel[:, 1]
    vel[:, 0], vel[:, 1] = forward * cy, forward * sy
    pos[0, :2] = 0.0
    pos[1:, :2] = np.cumsum(0.5 * (vel[1:, :2] + vel[:-1, :2]) * dt, axis=0)
    z_level = float(np.mean(pos[n_lead:, 2] - (1 - w[n_lead:]) * z_stand) /
                    max(float(np.mean(w[n_lead:])), 1e-9))
    pos[:, 2] = (1 - w) * z_stand + w * z_level
    vel[:, 2] = dw * (z_level - z_stand)
    eul[:, 1:] = 0.0
    omega[:, :2] = 0.0


@dataclass(frozen=True)
class _Source:
    """The roll-out samples a reference is made from: ``idx`` [K] the kept steps,
    ``t_src`` [K] their times (s), ``contact_src`` [K,4] their debounced flags,
    ``intervals`` per leg the stances [t_down, t_up) in roll-out time (s)."""

    ro: Rollout
    idx: np.ndarray
    t_src: np.ndarray
    contact_src: np.ndarray
    intervals: list[list]


@dataclass(frozen=True)
class _Clock:
    """The reference's clock: ``n`` nodes at ``time`` [n] (s), the first ``n_lead`` the
    stand (``t_lead`` s); ``tau`` [n] the roll-out time of every node (before ``tau0`` in
    the stand), ``tau_c`` [n] it clipped to the kept samples."""

    n: int
    n_lead: int
    time: np.ndarray
    t_lead: float
    tau0: float
    tau: np.ndarray
    tau_c: np.ndarray
    sigma: float  # the time scale: reference time = sigma x roll-out time


class _Frames(NamedTuple):
    """What every stance's foothold is computed from (step 5): the reference's pos [n,3],
    eul [n,3] and body rotations [n,3,3]; the source's unwrapped eul [K,3], rotations
    [K,3,3], CoM [K,3] and toe centres [K,4,3]; both robots' centred footprints [4,3];
    the reference's height scale."""

    pos: np.ndarray
    eul: np.ndarray
    rot: np.ndarray
    eul_src: np.ndarray
    rot_src: np.ndarray
    com_src: np.ndarray
    toe_src: np.ndarray
    feet_c: np.ndarray
    src_c: np.ndarray
    height_scale: float


def _load(rollout, where: str = "roll-out") -> tuple[Rollout, str]:
    if isinstance(rollout, (str, Path)):
        return Rollout.load_npz(rollout), str(rollout)
    return rollout, where


def _source_samples(ro: Rollout, opts: RolloutReferenceOptions, where: str) -> _Source:
    """Step 1: the samples after ``start_time`` (and before a fall), debounced, timed."""
    keep = ro.time >= opts.start_time - 1e-9
    if keep.sum() < 2:
        raise QuadretargetError(
            f"{where}: nothing left after start_time {opts.start_time} s (roll-out is {ro.time[-1]:.3f} s)"
        )
    if ro.fell:
        keep &= np.arange(ro.steps) < ro.fell_step
        if keep.sum() < 2:
            raise QuadretargetError(f"{where}: the policy fell before start_time")
    idx = np.flatnonzero(keep)
    t_src = ro.time[idx]
    contact_src = debounce(ro.contact, opts.debounce_window, opts.debounce_threshold)[idx]
    if not contact_src.any():
        raise QuadretargetError(f"{where}: no foot is ever in contact after debouncing")
    intervals = stance_intervals(ro, idx, contact_src, opts.substep_timing)
    if opts.substep_timing and opts.restore_stances:
        intervals, _ = restore_dropped_stances(ro, intervals, float(t_src[0]),
                                               float(t_src[-1] + ro.dt), opts.min_phase)
    return _Source(ro, idx, t_src, contact_src, intervals)


def _clock(s: _Source, opts: RolloutReferenceOptions, where: str) -> _Clock:
    """The stand, then the source from its first usable phase boundary on."""
    dt = opts.dt
    t_end = float(s.t_src[-1])
    tau0 = _choose_start(s.intervals, float(s.t_src[0]), t_end - 1.0 * dt, opts.min_support,
                         max(opts.min_phase, dt))
    shift = WEIGHT_SHIFT if opts.balance_time > 0 and opts.stand_time > 0 else 0.0
    n_lead = int(round((opts.stand_time + shift) / dt))
    sigma = float(opts.time_scale)  # "auto" is resolved before (_resolve_auto)
    n_gait = int(np.floor((t_end - tau0) * sigma / dt + 1e-9)) + 1
    if n_gait < 2:
        raise QuadretargetError(f"{where}: too short after its first usable phase")
    n = n_lead + n_gait
    time = np.arange(n) * dt
    t_lead = n_lead * dt
    tau = tau0 + (time - t_lead) / sigma  # source time of every node (before tau0: the stand)
    tau_c = np.clip(tau, s.t_src[0], t_end)
    return _Clock(n, n_lead, time, t_lead, tau0, tau, tau_c, sigma)


def _contacts(s: _Source, k: _Clock, opts: RolloutReferenceOptions,
              where: str) -> tuple[np.ndarray, dict]:
    """Steps 1-2: the flags [n,4] at the nodes (four feet in the stand), cleaned up; and
    the :func:`schedule_stats` of the 30 Hz flags before any of that."""
    dt = opts.dt
    min_nodes = int(np.ceil(opts.min_phase / dt - 1e-9)) if opts.min_phase > 0 else 0
    contact = np.ones((k.n, 4), dtype=bool)
    contact[k.n_lead:] = _flags_at(s.intervals, k.tau[k.n_lead:] + 0.5 * dt / k.sigma)
    hold = np.clip(np.searchsorted(s.t_src, k.tau[k.n_lead:] + 1e-9, side="right") - 1, 0,
                   len(s.t_src) - 1)
    before = schedule_stats(s.contact_src[hold], dt, opts.min_phase)
    single = int(np.floor(opts.max_single_stance / dt + 1e-9))
    contact = clean_schedule(contact, min_nodes, first=k.n_lead, single_nodes=single)
    if not contact[k.n_lead:].any():
        raise QuadretargetError(f"{where}: no stance left after the schedule clean-up")
    return contact, before


def _blend(k: _Clock, blend_time: float) -> tuple[np.ndarray, np.ndarray]:
    """The blend weight w [n] (0 -> 1 after the stand) and dw/dt [n], 1/s."""
    if blend_time > 0:
        w, dw = smoothstep((k.time - k.t_lead) / blend_time)
        dw = dw / blend_time
    else:
        w, dw = (k.time >= k.t_lead).astype(float), np.zeros(k.n)
    return w, dw


def _body(s: _Source, k: _Clock, w: np.ndarray, dw: np.ndarray, tgt: Robot, src: Robot,
          opts: RolloutReferenceOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray, float]:
    """Step 3: pos, vel, eul, omega [n,3] of the reference; the source's unwrapped Euler
    angles [K,3]; the height scale used."""
    ro, idx, t_src, tau_c, n = s.ro, s.idx, s.t_src, k.tau_c, k.n
    hs = opts.height_scale
    if hs is None:
        hs = nominal_com_height(tgt) / nominal_com_height(src)
    c = float(opts.velocity_scale)  # "auto" is resolved before (_resolve_auto)
    eul_src = ro.eul[idx].copy()
    eul_src[:, 0] = np.unwrap(eul_src[:, 0])
    e_s = _interp(tau_c, t_src, eul_src)
    om_s = _interp(tau_c, t_src, ro.omega[idx])
    com_s = _interp(tau_c, t_src, ro.com[idx])
    v_s = _interp(tau_c, t_src, ro.com_vel[idx])
    yaw0 = float(np.interp(k.tau0, t_src, eul_src[:, 0]))
    r0 = rot2(-yaw0)
    w_mid = np.concatenate([[0.0], 0.5 * (w[1:] + w[:-1])])
    pos = np.empty((n, 3))
    vel = np.empty((n, 3))
    d_xy = np.vstack([[0.0, 0.0], np.diff(com_s[:, :2], axis=0)]) @ r0.T
    pos[:, :2] = (c * k.sigma) * np.cumsum(w_mid[:, None] * d_xy, axis=0)
    vel[:, :2] = c * w[:, None] * (v_s[:, :2] @ r0.T)
    z_src, vz_src = hs * com_s[:, 2], hs * v_s[:, 2] / k.sigma
    if opts.max_height is not None:
        cap = float(opts.max_height)
        capped = z_src > cap
        z_src[capped] = cap
        vz_src[capped] = 0.0
    feet_c = centred_footprint(tgt)
    z_stand = float(-feet_c[:, 2].min() + tgt.foot_radius)
    pos[:, 2] = (1 - w) * z_stand + w * z_src
    vel[:, 2] = w * vz_src + dw * (z_src - z_stand)
    eul = np.empty((n, 3))
    eul[:, 0] = np.cumsum(w_mid * np.concatenate([[0.0], np.diff(e_s[:, 0])]))
    eul[:, 1:] = w[:, None] * e_s[:, 1:]
    omega = w[:, None] * om_s / k.sigma
    omega[:, 0] += dw * e_s[:, 2]  # d(w roll)/dt about body x (small angles)
    omega[:, 1] += dw * e_s[:, 1]  # d(w pitch)/dt about body y
    if opts.level_body:
        _level(pos, vel, eul, omega, w, dw, z_stand, k.n_lead, opts.dt)
    return pos, vel, eul, omega, eul_src, hs


def _slip_yaw(slips: list[Slip], k: _Clock, opts: RolloutReferenceOptions, pos: np.ndarray,
              vel: np.ndarray, eul: np.ndarray, omega: np.ndarray) -> None:
    """In place: the yaw of the reference limited where the source's stance feet slip
    (:func:`quadretarget.reference.slip.limit_slip_yaw`), its rate in ``omega``, the
    horizontal velocity and displacement turned with it."""
    on = slipping(slips, k.tau)
    on[: k.n_lead] = False
    if not on.any():
        return
    dt = opts.dt
    yaw = eul[:, 0].copy()
    assert opts.slip_yaw_rate is not None
    new = limit_slip_yaw(yaw, on, dt, float(opts.slip_yaw_rate))
    d = new - yaw
    rate = np.gradient(new, dt) - np.gradient(yaw, dt)
    step = np.diff(pos[:, :2], axis=0)
    mid = 0.5 * (d[1:] + d[:-1])
    c, sn = np.cos(mid), np.sin(mid)
    turned = np.stack([c * step[:, 0] - sn * step[:, 1], sn * step[:, 0] + c * step[:, 1]], axis=1)
    pos[1:, :2] = pos[0, :2] + np.cumsum(turned, axis=0)
    vel[:] = turn_velocity(vel, yaw, new)
    eul[:, 0] = new
    omega[:, 2] += rate


def _joints(s: _Source, k: _Clock, w: np.ndarray, tgt: Robot) -> np.ndarray:
    """Step 4: the swing joint angles [n,12], blended from the stand, within the limits."""
    joint = (1 - w)[:, None] * tgt.nominal_q + w[:, None] * _interp(k.tau_c, s.t_src,
                                                                     s.ro.joint[s.idx])
    return np.clip(joint, tgt.joint_lower, tgt.joint_upper)


def _foothold(s: _Source, k: _Clock, tgt: Robot, opts: RolloutReferenceOptions, fr: _Frames,
              w: np.ndarray, leg: int, k0: int, k1: int) -> tuple[np.ndarray, int, int]:
    """Step 5 for one stance of ``leg`` at nodes [k0, k1): its foothold (3,) world, and
    whether it came from the source (0/1) and was pulled in to stay within reach (0/1)."""
    ro, t_src, tau, dt = s.ro, s.t_src, k.tau, opts.dt
    pos, eul, rot, eul_src, rot_src, com_src, toe_src, feet_c, src_c, _ = fr
    km = (k0 + k1 - 1) // 2
    anchor = pos[km] + rot[km] @ feet_c[leg]
    foothold = np.array([anchor[0], anchor[1], tgt.foot_radius])
    if k0 < k.n_lead:  # standing from the start: where the stand put the foot
        foothold[:2] = (pos[0] + rot[0] @ feet_c[leg])[:2]
        return foothold, 0, 0
    # a stance of the source
    lo, hi = tau[k0] - 0.5 * ro.dt, tau[k1 - 1] + dt / k.sigma + 0.5 * ro.dt
    sel = (t_src >= lo) & (t_src <= hi) & s.contact_src[:, leg]
    if not sel.any():
        return foothold, 0, 0
    i_m = int(np.argmin(np.abs(t_src - tau[km])))
    src_anchor = com_src[i_m] + rot_src[i_m] @ src_c[leg]
    d = toe_src[sel, leg, :2].mean(axis=0) - src_anchor[:2]
    off = rot2(-eul_src[i_m, 0]) @ d  # source heading frame
    if opts.stance_width == "source":  # the source's width, x the height scale
        off[1] = (src_c[leg, 1] + off[1]) * fr.height_scale - feet_c[leg, 1]
    stride = float(opts.velocity_scale) * k.sigma  # fore-aft offsets scale with the stride
    want = anchor[:2] + w[km] * (rot2(eul[km, 0]) @ (off * np.array([stride, 1.0])))
    checks = [k0, km, k1 - 1]

    def fits(xy):
        return _fits(tgt, opts, rot, pos, leg, xy, checks)

    if fits(want):
        foothold[:2] = want
        return foothold, 1, 0
    a, b = 0.0, 1.0  # fraction of the offset kept
    for _ in range(12):
        mid = 0.5 * (a + b)
        if fits(anchor[:2] + mid * (want - anchor[:2])):
            a = mid
        else:
            b = mid
    foothold[:2] = anchor[:2] + a * (want - anchor[:2])
    return foothold, 1, 1


def _fits(tgt: Robot, opts: RolloutReferenceOptions, rot: np.ndarray, pos: np.ndarray,
          leg: int, xy: np.ndarray, nodes: list[int]) -> bool:
    """Whether ``leg``'s foothold at ``xy`` (2,) world, on the ground, is within reach at
    the reference's ``nodes`` (CoM ``pos``, body rotations ``rot``)."""
    p = np.array([xy[0], xy[1], tgt.foot_radius])
    return all(_reach_ok(tgt, leg, rot[kk].T @ (p - pos[kk]) + tgt.com_offset,
                         opts.max_leg_extension) for kk in nodes)


def _feet(s: _Source, k: _Clock, tgt: Robot, src: Robot, opts: RolloutReferenceOptions,
          contact: np.ndarray, joint: np.ndarray, pos: np.ndarray, eul: np.ndarray,
          eul_src: np.ndarray, w: np.ndarray, hs: float) -> tuple[np.ndarray, int, int]:
    """Step 5: ``foot_rel`` [n,4,3] (stance: foothold - CoM; swing: FK of the joints) and
    the numbers of source footholds and of those pulled in."""
    rot = rot_zyx(eul)
    fr = _Frames(pos, eul, rot, eul_src, rot_zyx(eul_src), s.ro.com[s.idx], s.ro.toe_pos[s.idx],
                 centred_footprint(tgt), centred_footprint(src), float(hs))
    feet = np.empty((k.n, 4, 3))
    for leg in range(4):
        q3 = joint[:, 3 * leg : 3 * leg + 3]
        fk = np.array([foot_position(tgt, leg, q) for q in q3]) - tgt.com_offset
        feet[:, leg] = np.einsum("tij,tj->ti", rot, fk)
    n_hold, n_clip = 0, 0
    for leg in range(4):
        for k0, k1 in true_runs(contact[:, leg]):
            foothold, held, clipped = _foothold(s, k, tgt, opts, fr, w, leg, k0, k1)
            n_hold += held
            n_clip += clipped
            feet[k0:k1, leg] = foothold[None, :] - pos[k0:k1]
    return feet, n_hold, n_clip


def _legs_apart(ref: Reference, tgt: Robot, opts: RolloutReferenceOptions
                ) -> tuple[Reference, ApartStats]:
    """``ref`` with its pairs' footholds and swing feet kept apart
    (:func:`quadretarget.reference.apart.keep_apart`, within the reach of every foothold)."""
    import dataclasses

    assert opts.leg_gap is not None
    joint = np.array(ref.joint, dtype=float)
    feet = np.array(ref.foot_rel, dtype=float)
    pos, eul = np.asarray(ref.pos, dtype=float), np.asarray(ref.eul, dtype=float)
    rot = rot_zyx(eul)
    stats = keep_apart(tgt, opts.leg_gap, np.asarray(ref.contact, dtype=bool), joint, pos, eul,
                       feet, lambda leg, xy, nodes: _fits(tgt, opts, rot, pos, leg, xy, nodes))
    return dataclasses.replace(ref, joint=joint, foot_rel=feet), stats


def _resolve_auto(s: _Source, src: Robot, tgt: Robot, opts: RolloutReferenceOptions
                  ) -> tuple[RolloutReferenceOptions, str]:
    """``opts`` with ``velocity_scale`` and ``max_height`` "auto" replaced by the automatic
    size adaptation (:func:`quadretarget.reference.scaling.adapt_size`) of the source
    motion's statistics; the adaptation's one-line explanation ("" if nothing was auto)."""
    from dataclasses import replace

    if opts.time_scale == AUTO:  # Froude time: sqrt of the leg-length ratio
        opts = replace(opts, time_scale=float(np.sqrt(leg_length(tgt) / leg_length(src))))
    if opts.velocity_scale != AUTO and opts.max_height != AUTO:
        return opts, ""
    eul = s.ro.eul[s.idx]
    try:
        stats = motion_stats(s.t_src, s.ro.com[s.idx], eul[:, 0], s.contact_src,
                             s.ro.com_vel[s.idx])
        size = adapt_size(src, tgt, stats)
    except ValueError as exc:
        raise QuadretargetError(f"automatic size adaptation failed: {exc}") from None
    return replace(
        opts,
        velocity_scale=size.velocity_scale if opts.velocity_scale == AUTO else opts.velocity_scale,
        max_height=size.max_height if opts.max_height == AUTO else opts.max_height,
    ), size.explanation


def from_rollout_info(
    rollout,
    target: Robot | str = "mini_cheetah",
    options: RolloutReferenceOptions | None = None,
    **overrides,
) -> tuple[Reference, RolloutReferenceInfo]:
    """As :func:`from_rollout`, also returning a :class:`RolloutReferenceInfo`.

    ``options`` None: the preset ``reference_default``; ``overrides`` replace its fields."""
    opts = reference_options(options, **overrides)
    ro, where = _load(rollout)
    tgt = target if isinstance(target, Robot) else get_robot(target)
    src = get_robot(ro.robot)
    dt = opts.dt

    s = _source_samples(ro, opts, where)
    opts, size_note = _resolve_auto(s, src, tgt, opts)
    k = _clock(s, opts, where)
    contact, before = _contacts(s, k, opts, where)
    w, dw = _blend(k, opts.blend_time)
    pos, vel, eul, omega, eul_src, hs = _body(s, k, w, dw, tgt, src, opts)
    slips: list[Slip] = []
    if opts.slip_speed is not None:
        slips = detect_slips(s.t_src, s.ro.toe_pos[s.idx], s.ro.contact[s.idx], opts.slip_speed)
        if opts.slip_yaw_rate is not None:
            _slip_yaw(slips, k, opts, pos, vel, eul, omega)
    joint = _joints(s, k, w, tgt)
    feet, n_hold, n_clip = _feet(s, k, tgt, src, opts, contact, joint, pos, eul, eul_src, w, hs)

    schedule = ContactSchedule.from_samples(k.time, contact)
    desc = (
        f"rollout:{ro.robot} policy={Path(ro.policy).name} motion={Path(ro.motion).name} "
        f"velocity_scale={float(opts.velocity_scale):g} height_scale={hs:.4g}"
        + (f" max_height={float(opts.max_height):g}" if opts.max_height is not None else "")
        + (f" time_scale={k.sigma:.4g}" if k.sigma != 1.0 else "")
        + f" stand={k.t_lead:.3f}s blend={opts.blend_time:g}s source_start={k.tau0:.3f}s"
    )
    ref = Reference(
        robot=tgt.name, time=k.time, eul=eul, pos=pos, omega=omega, vel=vel,
        joint=joint.reshape(k.n, 12), foot_rel=feet, contact=contact, schedule=schedule,
        source=desc,
    )
    if opts.balance_time > 0 and k.n_lead > 0:
        ref = balance_lead_in(ref, tgt, opts.stand_time, k.t_lead + opts.blend_time,
                              opts.balance_time)
    apart = ApartStats()
    if opts.leg_gap is not None:  # on the body as it moves once balanced
        ref, apart = _legs_apart(ref, tgt, opts)
    ref = add_lead_out(ref, tgt, opts.blend_out_time, opts.end_stand_time)
    info = RolloutReferenceInfo(
        lead_time=k.t_lead, source_start=k.tau0, rollout_time_offset=k.tau0 - k.t_lead,
        blend_time=opts.blend_time, schedule_before=before,
        schedule_after=schedule_stats(ref.contact[k.n_lead:], dt, opts.min_phase), footholds=n_hold,
        footholds_clipped=n_clip, velocity_scale=float(opts.velocity_scale),
        time_scale=float(opts.time_scale), height_scale=hs,
        max_height=None if opts.max_height is None else float(opts.max_height),
        size_adaptation=size_note, apart=apart, slips=tuple(slips),
    )
    return ref, info
