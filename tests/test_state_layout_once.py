"""The 24-entry HKD state layout is written in one place, ``quadretarget/core/state.py``.

Elsewhere in ``src/`` states are read and packed through its names (``EUL``, ``POS``,
``leg(i)``, ``pack``, ...). Two precise patterns find a layout written out again:

* a literal slice on a state or control array: an array named like one (``x``, ``x0``,
  ``xr``, ``xs``, ``xref``, ``u``, ``us``, ``states``, ``ref``, ``*_states``, ...) indexed by a
  slice whose bounds are layout boundaries (multiples of 3 up to 24), in any index
  position: ``x[9:12]``, ``xr[:, 12:]``, ``x[..., 3:6]``, ``xr[:, None, 3:6]``, ``x[:12]``;
* the state packed by hand: ``np.concatenate([... eul ..., ... pos ..., ... omega ...``.

Comments are not searched. The test scans every ``.py`` file under ``src/quadretarget``
(tracked or not), the files ``git grep`` would search and new ones.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "quadretarget"
THE_ONE_PLACE = SRC / "core" / "state.py"

BOUNDS = {str(3 * k) for k in range(9)}  # 0, 3, ..., 24
_NAME = r"(?:x|u|x\d|u\d|x[a-z]\w{0,3}|us|uk|\w*_states?|states?|ref|\w*_ref|ref_\w+)"
_INDEXED = re.compile(rf"(?<![\w.])(?:\w+\.)*(?P<name>{_NAME})\[(?P<index>[^\[\]]*)\]")
_SLICE = re.compile(r"^\s*(?P<a>\d+)?\s*:\s*(?P<b>\d+)?\s*$")
_PACKING = re.compile(r"concatenate\(\s*\[.*\beul\b.*\bpos\b.*\bomega\b")


def _layout_slice(index: str) -> bool:
    for part in index.split(","):
        m = _SLICE.match(part)
        if not m or (m["a"] is None and m["b"] is None):
            continue
        a, b = m["a"], m["b"]
        if (a is None or a in BOUNDS) and (b is None or b in BOUNDS) and not (b is None and a == "0"):
            return True
    return False


def layout_written_out(line: str) -> bool:
    """Whether one source line writes part of the state layout out (see the docstring)."""
    if _PACKING.search(line):
        return True
    return any(_layout_slice(m["index"]) for m in _INDEXED.finditer(line))


@pytest.mark.parametrize("line", [
    "x[9:12] = vel",
    "v_ref = heading_velocity(ref[:, 9:12], ref[:, 0])",
    "feet = xr[:, 12:].reshape(-1, 4, 3)",
    "fz = f((feet - xr[:, None, 3:6])[many])",
    "e = x[0:12] - xr[0:12]",
    "q = plan.states[:, 12:24]",
    "v = x[..., 3:6]",
    "w = self.x0[:12]",
    "f = us[:, :12]",
    "x = np.concatenate([r['eul'], r['pos'], r['omega'], r['vel'], qd], axis=1)",
    "self._wbody = np.concatenate([w.eul, w.pos, w.omega, w.vel]).astype(float)",
])
def test_pattern_finds_layout_slices(line):
    assert layout_written_out(line)


@pytest.mark.parametrize("line", [
    "x[S.VEL] = vel",  # the names
    "self.x[1:] = self.x[:-1]",  # a history buffer
    "d.qpos[0:3] = base_pos",  # MuJoCo's generalized coordinates
    "self.v[3:6] = omega",  # Pinocchio's velocity
    "inertia = np.linalg.inv(np.linalg.inv(mass)[3:6, 3:6])",
    "pos = env.reference.current[0:3].copy()",
    "box[3:6] = x_hi",  # a name that only starts like a state
    "q12[3 * leg : 3 * leg + 3]",
    "xs[0]",
    "x[0:]",
    "eul[:, 0] = np.cumsum(w * np.concatenate([[0.0], np.diff(e[:, 0])]))",
])
def test_pattern_ignores_other_arrays(line):
    assert not layout_written_out(line)


def test_state_layout_is_written_only_in_core_state():
    found = []
    for path in sorted(SRC.rglob("*.py")):
        if path == THE_ONE_PLACE:
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if layout_written_out(line.split("#", 1)[0]):
                found.append(f"  {path.relative_to(SRC.parents[1])}:{n}: {line.strip()}")
    assert not found, "state layout written outside core/state.py:\n" + "\n".join(found)

