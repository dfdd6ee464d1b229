"""One entry point for every reference source: ``load_reference(path, robot)``.

``path`` may be a reference ``.npz`` (:meth:`Reference.save_npz`), a directory in the
original controller's CSV format (``contact_post.csv`` + ``state_post.csv``), or a policy
roll-out directory (``rollout.npz``, from ``quadretarget rollout``), which is turned into a
reference for ``robot`` with the default adjustments.

Every reference comes out trackable from a stand to a stand: one that does not open with a
four-leg stand at rest gets the lead-in, one that does not end in one gets the lead-out
(:mod:`.leadout`, times from the preset ``reference_default``, as roll-out references
have them by construction); ``lead_in_out=False`` reads the file as it is.
"""

from __future__ import annotations

from pathlib import Path

from quadretarget.core.csv_format import CONTACT_FILE, STATE_FILE
from quadretarget.core.reference import Reference
from quadretarget.errors import QuadretargetError
from quadretarget.robots import Robot, get_robot

ROLLOUT_FILE = "rollout.npz"


def with_lead_in_and_out(ref: Reference, robot: Robot) -> Reference:
    """``ref`` with the preset's lead-in and lead-out where it lacks them."""
    from quadretarget.reference.from_rollout import reference_options
    from quadretarget.reference.leadout import add_lead_in, add_lead_out

    o = reference_options()
    ref = add_lead_in(ref, robot, o.stand_time, o.blend_time, o.balance_time)
    return add_lead_out(ref, robot, o.blend_out_time, o.end_stand_time)


def load_reference(
    path: str | Path, robot: str | Robot = "mini_cheetah", lead_in_out: bool = True
) -> Reference:
    """Read a reference for target ``robot`` from a .npz, a CSV directory or a roll-out dir
    (see the module docstring for the lead-in and lead-out)."""
    target = get_robot(robot) if isinstance(robot, str) else robot
    p = Path(path)
    if not p.exists():
        raise QuadretargetError(f"reference not found: {p}")
    try:
        if p.is_dir() and (p / ROLLOUT_FILE).is_file():
            from quadretarget.reference.from_rollout import from_rollout

            ref = from_rollout(p / ROLLOUT_FILE, target)
        elif p.is_dir() and (p / CONTACT_FILE).is_file() and (p / STATE_FILE).is_file():
            ref = Reference.from_csv(p, robot=target.name)
        elif p.is_dir():
            raise QuadretargetError(f"{p} holds neither {ROLLOUT_FILE} nor {CONTACT_FILE} + {STATE_FILE}")
        else:
            ref = Reference.load_npz(p)
    except QuadretargetError:
        raise
    except Exception as exc:  # a corrupt file: numpy/zip/csv errors of every kind
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise QuadretargetError(f"cannot read reference {p}: {msg}") from None
    if ref.robot != target.name:
        raise QuadretargetError(
            f"{p} is a reference for {ref.robot!r}, not for target {target.name!r}"
            " (make one with `quadretarget reference --target`)"
        )
    return with_lead_in_and_out(ref, target) if lead_in_out else ref
