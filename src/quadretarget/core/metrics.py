"""Tracking metrics of a closed-loop run (``metrics.json``), typed.

Velocities are compared in the heading frame: the measured CoM velocity rotated by the
measured yaw, the reference's by the reference's yaw (vx forward, vy left). Angles are
compared with the yaw difference wrapped to (-pi, pi]. RMS over the ticks tracked.

:class:`Metrics` is a retargeted run (``retarget``, ``demo``, a ``reproduce`` case),
:class:`BaselineMetrics` the ``reproduce`` baseline (the source policy on the target).
Cost of transport (``cot``, dimensionless): the joints' absolute mechanical work, the sum
over joints of ``|tau qd|`` integrated over the run, over ``m g d``, ``m`` the target
model's total mass, ``g`` :data:`~quadretarget.constants.GRAVITY` and ``d`` the horizontal
path length of the CoM (:func:`cost_of_transport`; None when the CoM did not move).

``to_json()`` gives each file's dictionary (keys in their order; numbers may be NaN,
which the writers turn into null); ``summary()`` the ``summary.json`` entry.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from quadretarget.constants import GRAVITY
from quadretarget.core.log import ClosedLoopLog, leg_contact_ticks
from quadretarget.core.state import StateView

RMS_KEYS = ("vx", "vy", "z", "roll", "pitch", "yaw")


def heading_velocity(vel: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(K, 2) [forward, left] velocity from world ``vel`` (K, 3) and heading ``yaw`` (K,)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * vel[:, 0] + s * vel[:, 1], -s * vel[:, 0] + c * vel[:, 1]], axis=1)


def tracked_series(log: ClosedLoopLog) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per RMS key the (measured, reference) series (K,) each, units m/s, m, rad."""
    ref = StateView(log.ref_state)
    v_meas = heading_velocity(log.com_vel, log.eul[:, 0])
    v_ref = heading_velocity(ref.vel, ref.yaw)
    yaw_ref = ref.yaw
    yaw_meas = yaw_ref + np.angle(np.exp(1j * (log.eul[:, 0] - yaw_ref)))
    return {
        "vx": (v_meas[:, 0], v_ref[:, 0]),
        "vy": (v_meas[:, 1], v_ref[:, 1]),
        "z": (log.com[:, 2], ref.pos[:, 2]),
        "roll": (log.eul[:, 2], ref.roll),
        "pitch": (log.eul[:, 1], ref.pitch),
        "yaw": (yaw_meas, yaw_ref),
    }


def joint_work(tau: np.ndarray, qd: np.ndarray, dt: float) -> float:
    """J: the sum over samples and joints of ``|tau qd| dt``; ``tau`` N m and ``qd`` rad/s
    (K, J), each sample's torque held for ``dt`` s at that sample's velocity."""
    return float(np.sum(np.abs(np.asarray(tau, float) * np.asarray(qd, float))) * dt)


def path_length(xy: np.ndarray) -> float:
    """m: the length of the polyline through the points ``xy`` (K, 2+); columns 0, 1 used."""
    p = np.asarray(xy, dtype=float)[:, :2]
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0


def cost_of_transport(
    work: float, distance: float, mass: float, gravity: float = GRAVITY
) -> float | None:
    """``work / (mass gravity distance)``: ``work`` J (:func:`joint_work`), ``distance`` m
    (:func:`path_length` of the CoM), ``mass`` kg, ``gravity`` m/s^2. None when the CoM
    travelled nothing or ``mass`` is not a positive number."""
    if not (math.isfinite(mass) and mass > 0) or not distance > 0:
        return None
    return float(work) / (mass * gravity * float(distance))


def log_cost_of_transport(log: ClosedLoopLog) -> float | None:
    """The cost of transport of ``log``'s tracked ticks: the torques the simulator applied
    (``log.applied_tau``), the joint velocities and CoM logged, the control tick as
    ``dt``, the log's ``mass_kg`` (None: fewer than 2 ticks, no mass, no distance)."""
    if len(log.time) < 2:
        return None
    dt = float(np.median(np.diff(log.time)))
    return cost_of_transport(joint_work(log.applied_tau, log.qd, dt), path_length(log.com),
                             float(log.mass_kg))


def _pct(a: np.ndarray, p: float) -> float:
    return float(np.percentile(a, p)) if len(a) else float("nan")


@dataclasses.dataclass(frozen=True)
class Rms:
    """RMS tracking errors (None: no tick tracked): vx, vy m/s (heading frame), z m (CoM
    height), roll, pitch, yaw rad."""

    vx: float | None
    vy: float | None
    z: float | None
    roll: float | None
    pitch: float | None
    yaw: float | None

    @classmethod
    def none(cls) -> Rms:
        return cls(None, None, None, None, None, None)

    def as_dict(self) -> dict[str, float | None]:
        return {k: getattr(self, k) for k in RMS_KEYS}


@dataclasses.dataclass(frozen=True)
class SolveStats:
    """MPC solve wall times, ms: the running solves' median, p90, max, mean (the initial,
    cold one apart: ``initial``); ``count`` solves in all, ``failed`` not accepted."""

    median: float
    p90: float
    max: float
    mean: float
    initial: float
    count: int
    failed: int

    def as_dict(self) -> dict[str, float | int]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class RunLabels:
    """What ran: target robot name, simulator (``mujoco`` / ``pybullet``), the reference's
    source (path or description), the fixed policy lag in s (None: the measured solve time),
    the trunk payload in kg and the ground friction coefficient the simulator was given
    (None: not given, i.e. no payload and the preset's friction)."""

    target: str
    sim: str
    reference: str
    latency_s: float | None
    payload_kg: float | None = None
    friction: float | None = None
    state: str | None = None  # what the controller read: "true" or "estimated"
    perturbations: str | None = None  # the others, core.perturb.Perturbations.label()
    # whether the simulated legs collided with each other (None: not told)
    self_collision: bool | None = None


@dataclasses.dataclass(frozen=True)
class CaseInfo:
    """A ``reproduce`` case: the source policy, its roll-out and the reference adjustment.

    policy, motion: paths; velocity_scale, height_scale (None: the robots' height ratio),
    max_height m (None: no cap); lead_time_s: the reference's stand and blend-in, s;
    rollout_steps, rollout_fell, rollout_wall_s (s); source_offset_s: roll-out time of
    reference time 0, s.
    """

    case: str
    source: str
    policy: str
    motion: str
    velocity_scale: float
    height_scale: float | None
    max_height: float | None
    lead_time_s: float
    rollout_steps: int
    rollout_fell: bool
    rollout_wall_s: float
    source_offset_s: float


@dataclasses.dataclass(frozen=True)
class Metrics:
    """The metrics of one retargeted closed-loop run.

    fell, fall_reason; survived_s, duration_s (s, rounded to 0.1 ms); rms; solve_ms;
    realtime_factor: simulated / wall time (``reproduce``: rendering excluded); sim_s,
    wall_s: simulated and wall time of the loop, s; compile_s: of the wall time, the part
    numba spent compiling kernels (0 but on a machine's first run), s; cot: cost of transport over the
    tracked ticks (None: not defined, see :func:`log_cost_of_transport`);
    leg_contact_ticks: ticks of the tracking with two legs touching each other, ``total``
    and per pair (``{"total": 14, "FR-FL": 12, ...}``,
    :func:`quadretarget.core.log.leg_contact_ticks`; zeros without self-collision). ``run``: what
    ran (None: unlabelled); ``render_s``: wall time spent rendering, s (``reproduce``); ``case``: the
    ``reproduce`` case.
    """

    fell: bool
    fall_reason: str
    survived_s: float
    duration_s: float
    rms: Rms
    solve_ms: SolveStats
    realtime_factor: float
    sim_s: float
    wall_s: float
    compile_s: float = 0.0
    cot: float | None = None
    leg_contact_ticks: dict[str, int] = dataclasses.field(
        default_factory=lambda: leg_contact_ticks(np.zeros((0, 6), dtype=bool)))
    run: RunLabels | None = None
    render_s: float | None = None
    case: CaseInfo | None = None

    @classmethod
    def from_log(cls, log: ClosedLoopLog) -> Metrics:
        """The metrics of ``log`` (unlabelled; add ``run`` etc. with ``dataclasses.replace``)."""
        rms: dict[str, float | None] = {}
        for key, (meas, ref) in tracked_series(log).items():
            rms[key] = float(np.sqrt(np.mean((meas - ref) ** 2))) if len(meas) else None
        ms = np.asarray(log.solve_ms, dtype=float)
        running = ms[1:] if len(ms) > 1 else ms  # the first, initial solve is reported apart
        solve = SolveStats(
            median=_pct(running, 50),
            p90=_pct(running, 90),
            max=float(running.max()) if len(running) else float("nan"),
            mean=float(running.mean()) if len(running) else float("nan"),
            initial=float(ms[0]) if len(ms) else float("nan"),
            count=int(len(ms)),
            failed=int(np.count_nonzero(~np.asarray(log.solve_ok, dtype=bool))),
        )
        return cls(
            fell=bool(log.fell),
            fall_reason=str(log.fall_reason),
            survived_s=round(float(log.survived_s), 4),
            duration_s=round(float(log.duration_s), 4),
            rms=Rms(**rms),
            solve_ms=solve,
            realtime_factor=float(log.sim_s / log.wall_s) if log.wall_s > 0 else math.inf,
            sim_s=round(float(log.sim_s), 4),
            wall_s=float(log.wall_s),
            compile_s=round(float(log.compile_s), 3),
            cot=log_cost_of_transport(log),
            leg_contact_ticks=log.leg_contact_ticks,
        )

    def to_json(self) -> dict[str, Any]:
        """The ``metrics.json`` dictionary."""
        out: dict[str, Any] = {
            "fell": self.fell,
            "fall_reason": self.fall_reason,
            "survived_s": self.survived_s,
            "duration_s": self.duration_s,
            "rms": self.rms.as_dict(),
            "solve_ms": self.solve_ms.as_dict(),
            "realtime_factor": self.realtime_factor,
            "sim_s": self.sim_s,
            "wall_s": self.wall_s,
            "compile_s": self.compile_s,
            "cot": self.cot,
            "leg_contact_ticks": dict(self.leg_contact_ticks),
        }
        if self.run is not None:
            out.update(target=self.run.target, sim=self.run.sim,
                       reference=self.run.reference, latency_s=self.run.latency_s,
                       payload_kg=self.run.payload_kg, friction=self.run.friction)
            for key in ("state", "perturbations", "self_collision"):
                if getattr(self.run, key) is not None:
                    out[key] = getattr(self.run, key)
        if self.render_s is not None:
            out["render_s"] = self.render_s
        if self.case is not None:
            out.update(dataclasses.asdict(self.case))
        return out

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` entry."""
        return _summary_entry(self.fell, self.fall_reason, self.survived_s, self.duration_s,
                              self.rms.as_dict(), self.solve_ms.median, self.solve_ms.p90,
                              self.realtime_factor, self.run.sim if self.run is not None else None,
                              dict(self.leg_contact_ticks))


def _summary_entry(
    fell: bool, fall_reason: str, survived_s: float, duration_s: float,
    rms: dict[str, float | None], median: float | None, p90: float | None,
    realtime_factor: float | None, sim: str | None,
    leg_contacts: dict[str, int] | None = None,
) -> dict[str, Any]:
    """One ``summary.json`` entry: the keys every case has, in their order
    (``leg_contact_ticks`` None: not tracked by the MPC, the baseline)."""
    return {
        "fell": fell,
        "fall_reason": fall_reason,
        "survived_s": survived_s,
        "duration_s": duration_s,
        "rms": rms,
        "solve_ms": {"median": median, "p90": p90},
        "realtime_factor": realtime_factor,
        "sim": sim,
        "leg_contact_ticks": leg_contacts,
    }


@dataclasses.dataclass(frozen=True)
class BaselineMetrics:
    """The ``reproduce`` baseline: the source policy run directly on the target.

    fell, fall_reason, survived_s, duration_s (s, rounded to 0.1 ms); realtime_factor
    (None: no wall time); case, source, target, sim (``pybullet``), policy, motion;
    max_abs_roll_deg, max_abs_pitch_deg, min_height_m (base height); and
    snapshot_replay_height_dev_m, the largest base-height difference, m, between the run
    and the poses the snapshots replay.
    """

    fell: bool
    fall_reason: str
    survived_s: float
    duration_s: float
    realtime_factor: float | None
    case: str
    source: str
    target: str
    sim: str
    policy: str
    motion: str
    max_abs_roll_deg: float
    max_abs_pitch_deg: float
    min_height_m: float
    snapshot_replay_height_dev_m: float

    def to_json(self) -> dict[str, Any]:
        """The ``metrics.json`` dictionary (no tracking: RMS and solve times null)."""
        out = dataclasses.asdict(self)
        head = {k: out.pop(k) for k in ("fell", "fall_reason", "survived_s", "duration_s")}
        return {
            **head,
            "rms": Rms.none().as_dict(),
            "solve_ms": {"median": None, "p90": None},
            **{"realtime_factor": out.pop("realtime_factor")},
            **out,
        }

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` entry (no tracking: RMS and solve times null)."""
        return _summary_entry(self.fell, self.fall_reason, self.survived_s, self.duration_s,
                              Rms.none().as_dict(), None, None, self.realtime_factor, self.sim)
