"""``quadretarget sweep SPEC [--workers N] [--address ADDR] [--out DIR] [--resume]``: many
closed-loop runs, each one a task on Ray.

The spec (a YAML file, or a built-in campaign's name: ``stress``) lists axes and their
product or an explicit list of cases (:mod:`quadretarget.eval.sweep_spec`); ``--reference
R`` replaces its reference axis. Without ``--address`` a local Ray instance runs the cases
on ``--workers`` cores (default: all); with it, the cases go to that Ray cluster (its
nodes need quadretarget installed and the reference files at the same paths).

Writes into ``DIR`` (default ``sweep-<spec name>``):

- ``results.parquet``: one row per case: the axes (reference, target, sim, preset, state,
  self_collision, seed, perturbation and its group, case_id, perturbation_spec), fell,
  fall_reason, survived_s, duration_s, rms.* , solve_ms.median/p90/max, realtime_factor,
  cot (when the metrics have it), leg_contact_ticks.total and .FR-FL ... (ticks with two
  legs touching, in all and per pair), wall_s and cpu_s (the case's wall and CPU time in its worker: on a
  busy machine the gap between them is time the case waited for a core) and error
  (empty unless the case raised). It is rewritten
  (under a temporary name, then renamed) after every finished case, so an interrupted
  sweep (Ctrl-C) leaves the finished cases in a complete file; ``--resume`` skips the
  cases already in it (by ``case_id``).
- ``summary.md``: survival rate and mean survival time per value of every axis, survival
  per perturbation x reference, per perturbation group, and the failed cases.
- ``survival.png`` (heat map: perturbation x reference), ``rms.png`` (distributions of the
  RMS errors over the cases that did not fall).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadretarget.errors import QuadretargetError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from quadretarget.eval.sweep_spec import Case, SweepSpec

RESULTS = "results.parquet"
LOCAL_OBJECT_STORE = 100 * 1024 * 1024  # bytes, a local instance's object store (Ray's minimum: 75 MiB)
SUMMARY = "summary.md"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", metavar="SPEC", help="sweep spec (YAML) or a built-in campaign"
                        " (stress)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="cases run at once (default: every core of the local Ray"
                        " instance or of the cluster)")
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="join this Ray cluster (ray://host:port or host:port) instead of"
                        " starting a local instance")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output directory (default: ./sweep-<spec name>)")
    parser.add_argument("--resume", action="store_true",
                        help="keep DIR/results.parquet and run only the cases not in it")
    parser.add_argument("--reference", default=None, metavar="FILE_OR_GAIT",
                        help="run the spec on this reference only (replaces its reference axis)")


# --------------------------------------------------------------------------- one case


def _reference(case: Case, robot: Any, settings: Any) -> Any:
    from quadretarget.eval.commands import load_reference, validate_reference
    from quadretarget.eval.demo import load_demo_settings
    from quadretarget.eval.sweep_spec import builtin_gait
    from quadretarget.reference.gait import make_gait

    gait = builtin_gait(case.reference)
    if gait is not None:
        # one tail of gait past the tracked end, as the demo's (presets/demo.yaml)
        tail = load_demo_settings().gait.tail
        ref = make_gait(robot, gait[0], speed=gait[1], duration=case.duration + tail,
                        sway=settings.leg_avoidance.enabled)
        validate_reference(ref, robot, settings, f"built-in {case.reference}")
        return ref
    return load_reference(Path(case.base_dir) / case.reference, robot, settings)


def metrics_row(metrics: Any) -> dict[str, Any]:
    """The result columns of one case's :class:`~quadretarget.core.metrics.Metrics`."""
    row: dict[str, Any] = {
        "fell": bool(metrics.fell), "fall_reason": metrics.fall_reason,
        "survived_s": float(metrics.survived_s), "duration_s": float(metrics.duration_s),
    }
    for k, v in metrics.rms.as_dict().items():
        row[f"rms.{k}"] = math.nan if v is None else float(v)
    for k in ("median", "p90", "max"):
        row[f"solve_ms.{k}"] = float(getattr(metrics.solve_ms, k))
    row["realtime_factor"] = float(metrics.realtime_factor)
    cot = getattr(metrics, "cot", None)
    if cot is not None:
        row["cot"] = float(cot)
    for k, v in getattr(metrics, "leg_contact_ticks", {}).items():
        row[f"leg_contact_ticks.{k}"] = int(v)
    return row


def run_case(case: Case) -> dict[str, Any]:
    """One case's results row; an exception is recorded in ``error``, never raised."""
    import dataclasses

    w0, c0 = time.perf_counter(), time.process_time()
    row = case.axes()
    try:
        from quadretarget.control.settings import load_control_settings
        from quadretarget.core.metrics import Metrics
        from quadretarget.eval.commands import settings_with_self_collision
        from quadretarget.robots import get_robot
        from quadretarget.runtime.experiment import run

        robot = get_robot(case.target)
        settings = load_control_settings(case.preset)
        if case.state:
            settings = dataclasses.replace(settings, state=case.state)
        settings = settings_with_self_collision(settings, case.self_collision or None)
        ref = _reference(case, robot, settings)
        p = case.perturbation.perturbations
        if case.seed:  # the seed axis shifts the entry's own seeds
            p = dataclasses.replace(p, noise_seed=p.noise_seed + case.seed,
                                    terrain_seed=p.terrain_seed + case.seed)
        duration = min(case.duration, float(ref.duration))
        log = run(robot, ref, settings, sim_kind=case.sim, duration=duration,
                  latency=case.latency, perturbations=p)
        row.update(metrics_row(Metrics.from_log(log)))
        row["error"] = ""
    except Exception as exc:  # recorded, the sweep goes on
        msg = str(exc).splitlines()[0] if str(exc) else ""
        row["error"] = f"{type(exc).__name__}: {msg}"
    row["wall_s"] = time.perf_counter() - w0
    row["cpu_s"] = time.process_time() - c0
    return row


# --------------------------------------------------------------------------- executors


def run_local(cases: Iterable[Case], on_row: Callable[[dict[str, Any]], None]) -> None:
    """Run the cases one after another in this process (tests, debugging)."""
    for c in cases:
        on_row(run_case(c))


def _package_path() -> str:
    """The ``PYTHONPATH`` a local Ray instance's workers inherit: the folder quadretarget
    is imported from first (so they import this copy, e.g. ``PYTHONPATH=src`` or pytest's
    ``src``, as the driver does), unless it is a site-packages folder every interpreter
    has already; then the user's own ``PYTHONPATH``."""
    import site
    import sysconfig

    import quadretarget

    here = str(Path(quadretarget.__file__).resolve().parents[1])
    paths = sysconfig.get_paths()
    sites = {str(Path(p).resolve()) for p in (*site.getsitepackages(), paths["purelib"],
                                              paths["platlib"])}
    rest = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != here]
    return os.pathsep.join(rest if here in sites else [here, *rest])


def _init_ray(workers: int | None, address: str | None) -> None:
    """Join ``address`` or start a local instance of ``workers`` CPUs.

    The local instance's processes inherit this process's environment, with two changes
    while it starts: ``PYTHONPATH`` begins with quadretarget's folder (a runtime
    environment would do the same, but a job with one waits for workers started for it,
    0.4-1.1 s here, instead of taking the ones Ray starts with the instance), and
    ``RAY_worker_niceness`` is 0 unless the user set it: Ray runs its workers 15 nice
    levels below the raylet by default, so behind any other busy process on the machine
    a case got a few per cent of a core; they run at this command's priority instead. Its
    object store is :data:`LOCAL_OBJECT_STORE` (only cases and rows travel through it):
    Ray's default, 30 % of the memory, took a second longer to set up (ray.init 3.0 ->
    2.0 s here)."""
    import ray

    kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                          "configure_logging": False}
    env: dict[str, str] = {}
    if address:
        kw["address"] = address
    else:  # a new local instance, even where `ray start` left a cluster to join
        kw["address"] = "local"
        kw["num_cpus"] = workers or os.cpu_count() or 1
        kw["object_store_memory"] = LOCAL_OBJECT_STORE
        env = {"PYTHONPATH": _package_path(),
               "RAY_worker_niceness": os.environ.get("RAY_worker_niceness", "0")}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        ray.init(**kw)
    except Exception as exc:
        raise QuadretargetError(f"cannot start or join Ray ({address or 'local'}):"
                                f" {str(exc).splitlines()[0] if str(exc) else exc}") from None
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def costliest_first(cases: Iterable[Case]) -> list[Case]:
    """The cases in the order Ray gets them: the costliest first, so that the last ones
    (while the other workers run out of cases) are short. A case's cost is its duration,
    then whether it has a height field (compiled for every case, and its contacts: about
    25 % more CPU time than a flat-ground case here); the spec's order otherwise."""
    return sorted(cases, key=lambda c: (-c.duration,
                                        -int(c.perturbation.perturbations.terrain_rms > 0)))


def _ray_tasks(cases: list[Case], on_row: Callable[[dict[str, Any]], None],
               workers: int | None) -> None:
    """The cases as Ray tasks on the instance this process is connected to, at most
    ``workers`` (default: its CPUs) at a time, costliest first; a finished task's worker
    gets the next case before ``on_row`` has its row. Ctrl-C (any exception) cancels the tasks in flight."""
    import ray

    limit = workers or max(int(ray.cluster_resources().get("CPU", 1)), 1)
    task = ray.remote(num_cpus=1, max_retries=0)(run_case)
    todo = costliest_first(cases)
    pending: dict[Any, Case] = {}

    def fill() -> None:
        while todo and len(pending) < limit:
            c = todo.pop(0)
            pending[task.remote(c)] = c

    try:
        fill()
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            finished = [(ref, pending.pop(ref)) for ref in done]
            fill()
            for ref, c in finished:
                try:
                    row = ray.get(ref)
                except Exception as exc:  # the worker died: still one row
                    row = {**c.axes(), "error": f"{type(exc).__name__}: ray task failed",
                           "wall_s": math.nan, "cpu_s": math.nan}
                on_row(row)
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)


def run_ray(cases: list[Case], on_row: Callable[[dict[str, Any]], None],
            workers: int | None = None, address: str | None = None,
            then: Callable[[], None] | None = None) -> None:
    """Run every case as one Ray task (1 CPU each), at most ``workers`` at a time, on a
    local instance or the cluster at ``address`` (:func:`_init_ray`; unless this process
    is connected already); ``on_row`` gets each row as its task finishes. ``then`` runs at
    the end (also after Ctrl-C), while the instance this started shuts down: that is 1-1.5
    s of waiting for its processes, which the summary and figures need not wait for."""
    import threading

    import ray

    started = not ray.is_initialized()
    if started:
        _init_ray(workers, address)
    shutdown = None
    try:
        _ray_tasks(cases, on_row, workers)
    finally:
        if started:
            shutdown = threading.Thread(target=ray.shutdown, name="ray-shutdown")
            shutdown.start()
        try:
            if then is not None:
                then()
        finally:
            if shutdown is not None:
                shutdown.join()


# --------------------------------------------------------------------------- results


class Results:
    """The rows so far, rewritten atomically to ``DIR/results.parquet`` on every add."""

    def __init__(self, out: Path, rows: list[dict[str, Any]] | None = None) -> None:
        self.out = out
        self.rows = list(rows or [])

    @property
    def done(self) -> set[str]:
        return {str(r["case_id"]) for r in self.rows}

    def add(self, row: dict[str, Any]) -> None:
        self.rows = [r for r in self.rows if r["case_id"] != row["case_id"]] + [row]
        self.write()

    def frame(self) -> pd.DataFrame:
        import pandas as pd

        df = pd.DataFrame(self.rows)
        for col in ("fell",):
            if col in df:
                df[col] = df[col].astype("boolean")
        return df

    def write(self) -> None:
        from quadretarget.fileio import write_atomic

        df = self.frame()
        write_atomic(self.out / RESULTS, ".parquet", lambda tmp: df.to_parquet(tmp, index=False))


def read_results(out: Path) -> list[dict[str, Any]]:
    import pandas as pd

    path = out / RESULTS
    if not path.exists():
        return []
    try:
        df = pd.read_parquet(path)
    except Exception as exc:
        raise QuadretargetError(f"--resume: cannot read {path}: {str(exc).splitlines()[0]}") from None
    if "case_id" not in df:
        raise QuadretargetError(f"--resume: {path} has no case_id column")
    rows = df.to_dict("records")
    return [{k: (v.item() if hasattr(v, "item") else v) for k, v in r.items()} for r in rows]


def run_sweep(spec: SweepSpec, out: str | Path, workers: int | None = None,
              address: str | None = None, resume: bool = False, executor: str = "ray",
              progress: bool = True) -> pd.DataFrame:
    """Run ``spec``'s cases (``executor`` "ray", or "local": in this process, one at a
    time), writing the files of the module docstring into ``out``; returns the results.
    Only the spec's cases are kept in the results, so a resumed sweep whose spec changed
    drops the rows of cases no longer in it."""
    from tqdm import tqdm  # type: ignore[import-untyped]

    from quadretarget.eval.checks import check_out_dir

    out = check_out_dir(out)
    if workers is not None and workers < 1:
        raise QuadretargetError(f"--workers must be >= 1, got {workers}")
    if executor not in ("ray", "local"):
        raise ValueError(f"executor must be ray or local, got {executor!r}")
    ids = {c.case_id for c in spec.cases}
    old = [r for r in read_results(out) if r["case_id"] in ids] if resume else []
    if not resume and (out / RESULTS).exists():
        raise QuadretargetError(f"{out / RESULTS} exists: give --resume to continue it or"
                                " another --out")
    out.mkdir(parents=True, exist_ok=True)
    results = Results(out, old)
    todo = [c for c in spec.cases if c.case_id not in results.done]
    bar = tqdm(total=len(spec.cases), initial=len(spec.cases) - len(todo), unit="case",
               file=sys.stderr, disable=not progress, desc=f"sweep {spec.name}")

    def on_row(row: dict[str, Any]) -> None:
        results.add(row)
        bar.update(1)

    finished = False

    def finish() -> None:  # once, after the last row (on Ray: while the instance stops)
        nonlocal finished
        finished = True
        bar.close()
        if results.rows:
            results.write()
            order = {c.case_id: i for i, c in enumerate(spec.cases)}
            df = results.frame()
            df = df.iloc[sorted(range(len(df)), key=lambda i: order[df["case_id"].iloc[i]])]
            write_summary(df.reset_index(drop=True), spec, out)

    try:
        if results.rows and not todo:
            results.write()
        if executor == "local":
            run_local(todo, on_row)
        elif todo:
            run_ray(todo, on_row, workers=workers, address=address, then=finish)
    finally:
        if not finished:
            finish()
    return results.frame()


# --------------------------------------------------------------------------- summary


def _rate_table(df: pd.DataFrame, by: str) -> str:
    ok = df[df["error"] == ""]
    g = ok.groupby(by, sort=False)
    lines = [f"| {by} | cases | survived | rate | mean survived s | median rms.vx |",
             "|---|---:|---:|---:|---:|---:|"]
    for key, part in g:
        n = len(part)
        s = int((~part["fell"].astype(bool)).sum())
        vx = part.loc[~part["fell"].astype(bool), "rms.vx"]
        med = f"{vx.median():.3f}" if len(vx) else "-"
        lines.append(f"| {key} | {n} | {s} | {100.0 * s / n:.0f} % |"
                     f" {part['survived_s'].mean():.2f} | {med} |")
    return "\n".join(lines)


def _pivot(df: pd.DataFrame, index: str, columns: str) -> str:
    ok = df[df["error"] == ""].copy()
    ok["survived"] = ~ok["fell"].astype(bool)
    tab = ok.pivot_table(index=index, columns=columns, values="survived", aggfunc="mean",
                         sort=False)
    cols = [str(c) for c in tab.columns]
    lines = [f"| {index} | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
    for key, row in tab.iterrows():
        cells = ["-" if math.isnan(v) else f"{100.0 * v:.0f} %" for v in row.to_numpy(float)]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _push_table(ok: pd.DataFrame) -> str:
    """Survival of the single-push cases of ``ok``, dv x direction."""
    import json

    rows = []
    for r in ok.itertuples():
        spec = json.loads(r.perturbation_spec)
        p = spec.get("push") or (spec.get("pushes") or [None])[0]
        if isinstance(p, dict) and len(spec) == 1:
            rows.append((float(p["dv"]), float(p.get("direction", 0.0)), not bool(r.fell)))
    if not rows:
        return ""
    dvs = sorted({a for a, _, _ in rows})
    dirs = sorted({b for _, b, _ in rows})
    lines = ["| dv m/s | " + " | ".join(f"{d:g}" for d in dirs) + " | all |",
             "|---|" + "---:|" * (len(dirs) + 1)]
    for dv in dvs:
        cells = []
        for d in dirs:
            hit = [s for a, b, s in rows if a == dv and b == d]
            cells.append(f"{sum(hit)}/{len(hit)}" if hit else "-")
        allv = [s for a, _, s in rows if a == dv]
        cells.append(f"{100.0 * sum(allv) / len(allv):.0f} %")
        lines.append(f"| {dv:g} | " + " | ".join(cells) + " |")
    cells = []
    for d in dirs:
        hit = [s for _, b, s in rows if b == d]
        cells.append(f"{sum(hit)}/{len(hit)}")
    held = sum(s for _, _, s in rows)
    cells.append(f"{held}/{len(rows)} ({100.0 * held / len(rows):.1f} %)")
    lines.append(f"| all up to {max(dvs):g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_summary(df: pd.DataFrame, spec: SweepSpec, out: Path) -> None:
    """``summary.md`` and the figures from the results (atomically, like the results)."""
    from quadretarget.fileio import write_text_atomic

    # references by their file or folder name in the tables (the results keep the paths)
    df = df.assign(reference=[Path(str(r)).name or str(r) for r in df["reference"]])
    n, n_err = len(df), int((df["error"] != "").sum())
    ok = df[df["error"] == ""]
    lat = "measured" if spec.latency is None else f"{1e3 * spec.latency:g} ms"
    cpu = float(df["cpu_s"].median()) if "cpu_s" in df else math.nan  # older results: none
    parts = [f"# Sweep: {spec.name}", "",
             f"{n} of {len(spec.cases)} cases finished ({n_err} raised), {spec.duration:g} s"
             f" each, latency {lat}; {len(ok) - int(ok['fell'].astype(bool).sum()) if len(ok) else 0}"
             f" of {len(ok)} survived. Wall time per case: median"
             f" {df['wall_s'].median():.1f} s"
             + ("" if math.isnan(cpu) else f" (CPU time {cpu:.1f} s)") + "."
             + (f" Leg-leg contact in {int((ok['leg_contact_ticks.total'] > 0).sum())} of"
                f" {len(ok)} cases." if "leg_contact_ticks.total" in ok.columns else ""), ""]
    if len(ok):
        for axis in ("reference", "target", "sim", "preset", "state", "self_collision", "seed",
                     "group"):
            if axis in ok.columns and (ok[axis].nunique() > 1 or axis == "group"):
                parts += [f"## Survival by {axis}", "", _rate_table(df, axis), ""]
        for ref, part in ok.groupby("reference", sort=False):
            pushes = _push_table(part)
            if pushes:
                parts += [f"## Pushes on {ref}: survival by velocity change (rows) and"
                          " direction (columns, degrees from the heading, 90 = left)", "",
                          pushes, ""]
        parts += ["## Survival by perturbation and reference", "",
                  _pivot(df, "perturbation", "reference"), ""]
        parts += ["Figures: survival.png (survival rate, perturbation x reference),"
                  " rms.png (RMS errors of the runs that did not fall).", ""]
        _figures(df, out)
    errs = df[df["error"] != ""]
    if len(errs):
        parts += ["## Cases that raised", "", "| perturbation | reference | error |",
                  "|---|---|---|"]
        parts += [f"| {r.perturbation} | {r.reference} | {r.error} |" for r in errs.itertuples()]
        parts.append("")
    write_text_atomic(out / SUMMARY, "\n".join(parts))


def _figures(df: pd.DataFrame, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ok = df[df["error"] == ""].copy()
    ok["survived"] = ~ok["fell"].astype(bool)
    tab = ok.pivot_table(index="perturbation", columns="reference", values="survived",
                         aggfunc="mean", sort=False)
    fig, ax = plt.subplots(figsize=(4 + 1.6 * tab.shape[1], 1.5 + 0.28 * tab.shape[0]))
    im = ax.imshow(tab.to_numpy(float), vmin=0, vmax=1, cmap="RdYlGn", aspect="auto")
    ax.set_xticks(range(tab.shape[1]), [Path(str(c)).name for c in tab.columns], fontsize=8)
    ax.set_yticks(range(tab.shape[0]), [str(i) for i in tab.index], fontsize=7)
    fig.colorbar(im, ax=ax, label="survival rate")
    ax.set_title("survival")
    fig.tight_layout()
    _save(fig, out / "survival.png")
    plt.close(fig)
    alive = ok[ok["survived"]]
    keys = [c for c in alive.columns if c.startswith("rms.")]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    data = [alive[k].dropna().to_numpy(float) for k in keys]
    if any(len(d) for d in data):
        ax.boxplot([d if len(d) else np.array([np.nan]) for d in data],
                   tick_labels=[k[4:] for k in keys])
    ax.set_ylabel("RMS error (m/s, m, rad)")
    ax.set_title(f"RMS errors of the {len(alive)} runs that did not fall")
    fig.tight_layout()
    _save(fig, out / "rms.png")
    plt.close(fig)


def _save(fig: Any, path: Path) -> None:
    from quadretarget.fileio import write_atomic

    write_atomic(path, ".png", lambda tmp: fig.savefig(tmp, dpi=110))


# --------------------------------------------------------------------------- command


def run(args: argparse.Namespace) -> int:
    from quadretarget.eval.sweep_spec import load_spec
    from quadretarget.extras import require

    require("sweep", "`quadretarget sweep`")
    if args.workers is not None and args.workers < 1:
        raise QuadretargetError(f"--workers must be >= 1, got {args.workers}")
    spec = load_spec(args.spec, reference=args.reference)
    out = Path(args.out or f"sweep-{spec.name}")
    t0 = time.perf_counter()
    df = run_sweep(spec, out, workers=args.workers, address=args.address, resume=args.resume)
    ok = df[df["error"] == ""]
    survived = int((~ok["fell"].astype(bool)).sum()) if len(ok) else 0
    print(f"{len(df)} cases: {survived} survived, {len(ok) - survived} fell,"
          f" {len(df) - len(ok)} raised; {time.perf_counter() - t0:.1f} s")
    print(f"wrote {out / RESULTS}, {out / SUMMARY}")
    return 0
