"""Record the golden closed-loop logs (run once, before a refactor; see test_golden.py).

    .venv/bin/python tests/golden/record.py ../shared
    .venv/bin/python tests/golden/record.py ../shared --defaults

The defaults' two runs (``golden_cases.DEFAULT_CASES``) are recorded with every default of
the closed loop of the code without the simulators' leg self-collision (main's, on the
path first: ``PYTHONPATH=<a checkout of main>/src .venv/bin/python tests/golden/record.py
../shared --defaults``); ``--self-collision off`` must reproduce them bit for bit.

Two 4 s runs on the Mini Cheetah in MuJoCo with a fixed 3 ms policy lag: the built-in
trot (0.5 m/s) and the A1 trot policy's roll-out turned into a reference. Every field of
the log that does not depend on the wall clock is stored, every STRIDE-th tick.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from golden_cases import DEFAULT_CASES, STRIDE, run_case, run_default_case  # noqa: E402


def main() -> None:
    shared = Path(sys.argv[1])
    if "--defaults" in sys.argv[2:]:
        cases = [(name, run_default_case) for name in DEFAULT_CASES]
    else:
        cases = [(name, run_case) for name in ("builtin_trot", "a1_trot_rollout")]
    for name, case in cases:
        arrays = case(name, shared)
        np.savez_compressed(HERE / f"{name}.npz", **arrays)
        print(name, {k: v.shape for k, v in arrays.items()}, "stride", STRIDE)


if __name__ == "__main__":
    main()
