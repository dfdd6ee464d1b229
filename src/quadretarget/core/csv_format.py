"""The original HKD-MPC controller's CSV reference format (``contact_post.csv``,
``state_post.csv``), read and written.

Two layouts, both written by the original tools (shared/facts/hkd-mpc.md), both read;
:func:`write` writes the first:

1. contact_post.csv: header ``FR,RL,HR,HL,startTime,endTime,horizon`` (the second column
   is FL); per phase four stance flags, start and end time (s) and its number of nodes.
   state_post.csv: no header; per row the phase index then the 24-state reference,
   horizon + 1 rows per phase (the last one at the phase's end time).
2. contact_post.csv: header ``FR,RL,HR,HL,startTime,endTime,startIdx, endIdx,``; per
   phase four flags, start and end time, then the first and last row (inclusive, 0-based)
   of the phase in state_post.csv (``endIdx - startIdx`` = the phase's nodes).
   state_post.csv: the 24 state values per row, no phase-index column.

In both, node k of a phase is at its start time + k dt, one dt for every phase; the
state in the layout of
:mod:`quadretarget.core.state`, except that a stance leg holds its foot position minus the
CoM (world axes, m), a swing leg its joint angles (canonical convention, rad).

:func:`read_fields` gives the fields of a :class:`~quadretarget.core.reference.Reference`
(``Reference.from_csv`` builds it), :func:`write` writes one (``Reference.to_csv``); this
module knows the reference only through those fields.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import numpy as np

from quadretarget.core.schedule import ContactSchedule
from quadretarget.core.state import EUL, LEGS, OMEGA, POS, VEL, YAW, leg_coordinates, pack
from quadretarget.errors import QuadretargetError
from quadretarget.fileio import read_text_bounded, write_text_atomic
from quadretarget.spatial import rot_zyx

CONTACT_FILE = "contact_post.csv"
STATE_FILE = "state_post.csv"


class _Sampled(Protocol):
    """What :func:`write` needs of a reference."""

    @property
    def schedule(self) -> ContactSchedule: ...

    @property
    def dt(self) -> float: ...

    def interp(self, t: np.ndarray | float) -> dict[str, np.ndarray]: ...


def _read_rows(path: Path, skip_header: bool) -> list[list[float]]:
    if not path.is_file():
        raise QuadretargetError(f"reference CSV not found: {path}")
    rows = []
    lines = read_text_bounded(path, "reference CSV").splitlines()  # at most MAX_TEXT_BYTES
    for n, line in enumerate(lines[1:] if skip_header else lines, start=2 if skip_header else 1):
        cells = [c.strip() for c in line.split(",") if c.strip()]
        if not cells:
            continue
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            shown = line if len(line) <= 60 else line[:57] + "..."
            raise QuadretargetError(f"{path.name} line {n}: not a number in {shown!r}") from None
    return rows


def _header(path: Path) -> list[str]:
    if not path.is_file():
        raise QuadretargetError(f"reference CSV not found: {path}")
    try:
        with open(path, encoding="utf-8") as f:
            first = f.readline(4096)
    except (OSError, UnicodeDecodeError) as exc:
        raise QuadretargetError(f"cannot read reference CSV {path}: {exc}") from None
    return [c.strip() for c in first.split(",") if c.strip()]


def _check_step(ph: np.ndarray, horizon: np.ndarray) -> float:
    """The one node step (s) of phases with start/end times ph[:, 4:6] and nodes horizon."""
    if np.any(horizon < 1):
        raise QuadretargetError(f"{CONTACT_FILE}: every phase needs at least one node")
    dts = (ph[:, 5] - ph[:, 4]) / horizon
    dt = float(np.median(dts))
    if not dt > 0 or np.any(np.abs(dts - dt) > 1e-6):
        raise QuadretargetError("reference CSV phases do not share one node time step")
    return dt


def _rows_per_phase(horizon: np.ndarray) -> np.ndarray:
    """How many nodes of each phase the reference keeps: h each, the last phase h + 1 (its
    end row)."""
    rows: np.ndarray = np.r_[horizon[:-1], horizon[-1] + 1]
    return rows


def _read_pair(directory: Path, phase_fields: int, phase_what: str, state_fields: int,
               state_what: str) -> tuple[np.ndarray, np.ndarray]:
    """The phase rows (P, phase_fields) and state rows (n, state_fields) of a CSV pair,
    checked for their field counts and finite numbers."""
    phases = _read_rows(directory / CONTACT_FILE, skip_header=True)
    states = _read_rows(directory / STATE_FILE, skip_header=False)
    if not phases or any(len(p) != phase_fields for p in phases):
        raise QuadretargetError(
            f"{CONTACT_FILE}: each phase row needs {phase_fields} fields ({phase_what})")
    if any(len(s) != state_fields for s in states):
        raise QuadretargetError(f"{STATE_FILE}: each row needs {state_fields} fields ({state_what})")
    ph, st = np.array(phases), np.array(states)
    if not np.all(np.isfinite(st)) or not np.all(np.isfinite(ph)):
        raise QuadretargetError("reference CSV contains NaN or inf")
    return ph, st


def _layout_horizon(directory: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """Layout 1 (``horizon`` column, phase-indexed state rows): phases (P, 7), the kept
    state rows (n, 24), dt."""
    ph, st = _read_pair(directory, 7, "4 flags, start, end, horizon", 25,
                        "phase index + 24 states")
    horizon = ph[:, 6].astype(int)
    expected = int(np.sum(horizon + 1))
    if np.any(horizon < 1) or len(st) != expected:
        raise QuadretargetError(f"{STATE_FILE} has {len(st)} rows; {CONTACT_FILE} asks for {expected}")
    dt = _check_step(ph, horizon)
    # rows 0..h-1 of each phase, plus the final row of the last phase
    offsets = np.concatenate([[0], np.cumsum(horizon + 1)])
    keep = np.concatenate([np.arange(o, o + h) for o, h in zip(offsets[:-1], horizon)]
                          + [[offsets[-1] - 1]])
    if np.any(st[keep, 0].astype(int) != np.repeat(np.arange(len(ph)), _rows_per_phase(horizon))):
        raise QuadretargetError(f"{STATE_FILE}: phase indices do not follow {CONTACT_FILE}")
    return ph, st[keep, 1:], dt


def _layout_index(directory: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """Layout 2 (``startIdx, endIdx`` columns, bare state rows): phases (P, 7) with the
    node count in column 6 as layout 1 has it, the kept state rows (n, 24), dt."""
    ph, st = _read_pair(directory, 8, "4 flags, start, end, startIdx, endIdx", 24,
                        "the 24 state values")
    first, last = ph[:, 6], ph[:, 7]
    if np.any(first != np.round(first)) or np.any(last != np.round(last)):
        raise QuadretargetError(f"{CONTACT_FILE}: startIdx and endIdx must be whole row numbers")
    first, last = first.astype(int), last.astype(int)
    horizon = last - first
    if (np.any(horizon < 1) or first[0] < 0 or last[-1] >= len(st)
            or np.any(first[1:] < last[:-1])):
        raise QuadretargetError(
            f"{CONTACT_FILE}: row ranges startIdx..endIdx must be increasing, at least one node"
            f" each and inside {STATE_FILE} ({len(st)} rows)")
    dt = _check_step(ph, horizon)
    keep = np.concatenate([np.arange(a, a + h) for a, h in zip(first, horizon)] + [[last[-1]]])
    return np.column_stack([ph[:, :6], horizon]), st[keep], dt


def read_fields(directory: str | Path, robot: str = "mini_cheetah") -> dict[str, Any]:
    """The fields of a reference (keyword arguments of ``Reference``) from the original CSV
    pair in ``directory`` (either layout), for target ``robot``."""
    from quadretarget.robots import get_robot
    from quadretarget.robots.kinematics import foot_position

    directory = Path(directory)
    target = get_robot(robot)
    header = _header(directory / CONTACT_FILE)
    if "startIdx" in header or "endIdx" in header:
        ph, x, dt = _layout_index(directory)
    else:
        ph, x, dt = _layout_horizon(directory)
    horizon = ph[:, 6].astype(int)
    flags = ph[:, :4] > 0.5
    contact = np.repeat(flags, _rows_per_phase(horizon), axis=0)
    n = len(x)
    time = np.arange(n) * dt
    eul, pos, omega, vel, qd = x[:, EUL], x[:, POS], x[:, OMEGA], x[:, VEL], x[:, LEGS].reshape(n, 4, 3)
    eul = eul.copy()
    eul[:, YAW] = np.unwrap(eul[:, YAW])
    joint = np.where(contact[:, :, None], target.nominal_q.reshape(4, 3), qd)
    foot_rel = qd.copy()
    rot = rot_zyx(eul)
    for leg in range(4):
        swing = ~contact[:, leg]
        for k in np.flatnonzero(swing):
            foot_rel[k, leg] = rot[k] @ (foot_position(target, leg, qd[k, leg]) - target.com_offset)
    schedule = ContactSchedule(flags, ph[:, 4] - ph[0, 4], ph[:, 5] - ph[0, 4])
    return dict(
        robot=robot, time=time, eul=eul, pos=pos, omega=omega, vel=vel,
        joint=joint.reshape(n, 12), foot_rel=foot_rel, contact=contact, schedule=schedule,
        source=f"csv:{directory}",
    )


def write(ref: _Sampled, directory: str | Path) -> Path:
    """Write ``ref`` as contact_post.csv + state_post.csv in ``directory`` (atomically)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    sch = ref.schedule
    lines_c = ["FR,RL,HR,HL,startTime,endTime,horizon,"]  # layout 1
    lines_s: list[str] = []
    for i in range(sch.n_phases):
        h = max(1, int(round((sch.end[i] - sch.start[i]) / ref.dt)))
        flags = sch.contacts[i]
        lines_c.append(",".join(str(int(f)) for f in flags) + f", {sch.start[i]:.3f}, {sch.end[i]:.3f},{h} ")
        t = sch.start[i] + np.arange(h + 1) * ref.dt
        r = ref.interp(t)
        x = pack(r["eul"], r["pos"], r["omega"], r["vel"],
                 leg_coordinates(flags[None, :], r["foot_rel"], r["joint"]))
        lines_s.extend(f"{i}," + ",".join(repr(float(v)) for v in row) for row in x)
    for name, lines in ((CONTACT_FILE, lines_c), (STATE_FILE, lines_s)):
        write_text_atomic(directory / name, "\n".join(lines) + "\n")
    return directory
