"""Roll-outs cached on disk: a policy rolled out once in its environment is read back next
time (``quadretarget demo`` starts at once the second time).

The key is a hash of everything the roll-out depends on: the policy file's bytes, the
motion clip's bytes, the robot, the number of steps, every setting of the environment
(:class:`~quadretarget.source.env.SourceEnvConfig`), the roll-out file format, the
package's and PyBullet's versions. Entries are ``rollouts/<key>.npz`` under
:func:`quadretarget.fileio.user_cache_dir` (``$QUADRETARGET_CACHE``, else
``$XDG_CACHE_HOME/quadretarget``, default ``~/.cache/quadretarget``), written atomically;
an entry that cannot be read is rolled out again and replaced.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from quadretarget.core.rollout import FORMAT, Rollout
from quadretarget.errors import QuadretargetError
from quadretarget.fileio import user_cache_dir
from quadretarget.source.env import SourceEnvConfig, env_config

CACHE_SUBDIR = "rollouts"


def _file_digest(path: Path, what: str) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise QuadretargetError(f"cannot read {what} {path}: {exc.strerror or exc}") from None


def rollout_key(
    policy_path: str | Path, motion_path: str | Path, robot: str, steps: int, cfg: SourceEnvConfig
) -> str:
    """The cache key (hex) of a roll-out: see the module docstring."""
    from importlib.metadata import PackageNotFoundError, version

    import quadretarget

    try:
        pybullet_version = version("pybullet")
    except PackageNotFoundError:  # pragma: no cover - pybullet is a dependency
        pybullet_version = "unknown"

    parts = {
        "policy": _file_digest(Path(policy_path), "policy"),
        "motion": _file_digest(Path(motion_path), "motion"),
        "robot": robot,
        "steps": int(steps),
        "env": dataclasses.asdict(cfg),
        "format": FORMAT,
        "quadretarget": quadretarget.__version__,
        "pybullet": pybullet_version,
    }
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def cache_path(key: str) -> Path:
    return user_cache_dir() / CACHE_SUBDIR / f"{key}.npz"


def cached_rollout(
    policy_path: str | Path,
    motion_path: str | Path,
    robot: str,
    steps: int,
    cfg: SourceEnvConfig | None = None,
    progress: bool = True,
) -> tuple[Rollout, bool]:
    """The roll-out of ``policy_path`` imitating ``motion_path`` on ``robot`` for ``steps``
    policy steps (:func:`quadretarget.source.rollout.run_rollout`), from the cache when it
    holds it; returns (roll-out, True if it came from the cache). The roll-out names the
    policy and motion paths given here either way."""
    from quadretarget.source.rollout import run_rollout

    cfg = cfg or env_config(robot)
    path = cache_path(rollout_key(policy_path, motion_path, robot, steps, cfg))
    policy, motion = str(policy_path), str(motion_path)
    if path.is_file():
        try:
            return dataclasses.replace(Rollout.load_npz(path), policy=policy, motion=motion), True
        except QuadretargetError:
            pass  # a damaged entry: roll out again and replace it
    ro = run_rollout(policy_path, motion_path, robot, steps, progress=progress, cfg=cfg)
    ro = dataclasses.replace(ro, policy=policy, motion=motion)
    try:
        ro.save_npz(path)
    except (OSError, QuadretargetError):
        pass  # a read-only cache costs the next run its roll-out, nothing else
    return ro, False
