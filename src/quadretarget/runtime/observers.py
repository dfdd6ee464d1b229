"""Hooks into the closed loop: what progress bars, video and snapshots watch.

The runner calls, in this order: ``on_start`` once after the simulator is reset;
``on_plan`` after every MPC solve; ``on_tick`` every control tick that is stepped, after
the torque is known and before the simulator steps (``state`` is the state that tick's
torque was computed from, so a frame rendered here shows it); ``on_end`` once with the log
(not after an exception). Ticks ``k`` count from the start of the stand-up: ``k -
n_stand`` is the tracking tick, at reference time ``(k - n_stand) * control_dt``.
Observers only watch: they must not step or reset the simulator.
"""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.core.log import ClosedLoopLog
    from quadretarget.mpc.plan import Plan
    from quadretarget.sim import SimState, Simulator


class Observer(Protocol):
    """Closed-loop hooks; subclasses override the ones they need (the others do nothing)."""

    def on_start(self, sim: Simulator, n_stand: int, n_ticks: int) -> None:
        """The run begins: ``n_stand`` stand-up ticks, then tracking; ``n_ticks`` in all."""
        return None

    def on_tick(self, k: int, n: int, state: SimState) -> None:
        """Tick ``k`` of ``n`` is about to be stepped from ``state``."""
        return None

    def on_plan(self, t: float, plan: Plan, accepted: bool) -> None:
        """A solve requested at reference time ``t`` returned ``plan`` (``accepted``: it
        will be used)."""
        return None

    def on_end(self, log: ClosedLoopLog) -> None:
        """The run ended (tracked to the end, fell, or the initial solve failed)."""
        return None


class ProgressBar(Observer):
    """A tqdm bar of control ticks on stderr, updated every ``every`` ticks.

    While numba compiles a kernel inside the loop (a machine's first run, when nothing
    compiled the kernels ahead: :mod:`quadretarget.runtime.warmup`) the bar says so, and
    the compile time is left out of its rate and estimate (``tqdm.unpause``): the bar's
    remaining time is the loop's, not one made from compile time; its postfix keeps the
    seconds spent compiling."""

    COMPILING = "compiling numba kernels (a first run; the next runs load them)"

    def __init__(self, desc: str, every: int = 50, leave: bool = True,
                 disable: bool = False) -> None:
        from tqdm import tqdm  # type: ignore[import-untyped]

        self.every = int(every)
        self.desc = desc
        self.bar = tqdm(total=1, unit="tick", file=sys.stderr, disable=disable, desc=desc,
                        mininterval=0.5, leave=leave)
        self.compile_s = 0.0
        self._depth = 0
        self._t0 = 0.0
        self._compiled = False  # a compile ended since the last update
        self._listener: object | None = None

    def on_start(self, sim: Simulator, n_stand: int, n_ticks: int) -> None:
        if self.bar.disable or self._listener is not None:
            return
        from numba.core import event

        bar = self

        class _Listener(event.Listener):  # type: ignore[misc]
            def on_start(self, ev: object) -> None:
                bar._compile_started()

            def on_end(self, ev: object) -> None:
                bar._compile_ended()

        self._listener = _Listener()
        event.register("numba:compile", self._listener)

    def _compile_started(self) -> None:
        if self._depth == 0:
            self._t0 = time.perf_counter()
            self.bar.set_description_str(f"{self.desc}: {self.COMPILING}", refresh=True)
        self._depth += 1

    def _compile_ended(self) -> None:
        self._depth -= 1
        if self._depth == 0:
            self.compile_s += time.perf_counter() - self._t0
            self._compiled = True

    def on_tick(self, k: int, n: int, state: SimState) -> None:
        if self.bar.total != n:
            self.bar.total = n
        if k % self.every == 0 or k == n - 1:
            if self._compiled:  # the time since the last update was mostly compiling
                self._compiled = False
                self.bar.unpause()
                self.bar.set_description_str(self.desc, refresh=False)
                self.bar.set_postfix_str(f"{self.compile_s:.0f} s compiling", refresh=False)
            self.bar.update(k + 1 - self.bar.n)

    def close(self) -> None:
        if self._listener is not None:
            from numba.core import event

            event.unregister("numba:compile", self._listener)
            self._listener = None
        self.bar.close()

    def on_end(self, log: ClosedLoopLog) -> None:
        self.close()


# the parts of a control tick :class:`TickTimer` times, in its columns' order
TICK_PARTS = ("sim", "state", "lowlevel", "mpc", "log", "total")


class TickTimer(Observer):
    """Wall time of every control tick, split by part (``bench loop``).

    The runner finds a timer among its observers and then times each tick's parts with
    ``time.perf_counter``; without one it takes no times at all. ``ms`` (n_ticks, 6)
    holds, per tick ``k`` (stand-up included), the ms spent in each of
    :data:`TICK_PARTS`: ``sim`` the simulator's step, ``state`` reading its state and the
    whole-body CoM, ``mpc`` the replan (measured state, solve), ``log`` the per-tick record,
    ``lowlevel`` the rest (the low level's torque, reference sampling, fall check),
    ``total`` the whole tick. ``first_tick`` is ``time.perf_counter()`` at the start of
    the first tick; ``n`` the ticks timed. ``cpu_ms`` (n_ticks,): each tick's CPU time
    of this thread (``time.thread_time``), ms: on a loaded machine wall time also counts
    the other processes' turns, CPU time much less. Both are float32 (a µs of a 2 ms
    tick to 1e-7 relative), 28 bytes a tick: 8.4 MB for a 10-minute run.
    """

    SIM, STATE, LOWLEVEL, MPC, LOG, TOTAL = range(len(TICK_PARTS))

    def __init__(self) -> None:
        self.ms = np.zeros((0, len(TICK_PARTS)), np.float32)
        self.cpu_ms = np.zeros(0, np.float32)
        self.row = [0.0] * len(TICK_PARTS)  # the tick being timed, s
        self._cpu0 = 0.0
        self.n = 0
        self.n_stand = 0
        self.first_tick = float("nan")

    def on_start(self, sim: Simulator, n_stand: int, n_ticks: int) -> None:
        self.ms = np.zeros((n_ticks, len(TICK_PARTS)), np.float32)
        self.cpu_ms = np.zeros(n_ticks, np.float32)
        self.n, self.n_stand = 0, n_stand
        self.first_tick = float("nan")

    def begin(self) -> None:
        """A tick starts: its parts are zeroed."""
        self.row = [0.0] * len(TICK_PARTS)
        self._cpu0 = time.thread_time()

    def add(self, part: int, seconds: float) -> None:
        self.row[part] += seconds

    def end(self, k: int, total: float) -> None:
        """Tick ``k`` took ``total`` s: its row (ms) stored, ``lowlevel`` the remainder."""
        r = self.row
        r[self.TOTAL] = total
        r[self.LOWLEVEL] = total - (r[self.SIM] + r[self.STATE] + r[self.MPC] + r[self.LOG])
        self.ms[k] = [v * 1e3 for v in r]
        self.cpu_ms[k] = (time.thread_time() - self._cpu0) * 1e3
        self.n = k + 1
