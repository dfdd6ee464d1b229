"""Optional dependencies: what one command or option needs beyond the main job's install.

``pip install quadretarget`` (or ``-e .``) installs what ``demo``, ``retarget``,
``reproduce`` and the other commands need; ``sweep`` needs the ``sweep`` extra (Ray,
pandas, pyarrow) and ``--video`` the ``video`` extra (imageio, imageio-ffmpeg). The test
extra includes both. :func:`require` stops a command whose extra is missing with a
one-line error naming the pip command (exit 2), before it does any work.
"""

from __future__ import annotations

import importlib.util

from quadretarget.errors import QuadretargetError

# extra -> the modules it installs (import names)
EXTRAS = {"sweep": ("ray", "pandas", "pyarrow"), "video": ("imageio", "imageio_ffmpeg")}


def missing(extra: str) -> list[str]:
    """The modules of ``extra`` that cannot be imported."""
    return [m for m in EXTRAS[extra] if importlib.util.find_spec(m) is None]


def require(extra: str, what: str) -> None:
    """A :class:`QuadretargetError` naming ``what`` (the command or option) and the pip
    command where a module of ``extra`` is missing."""
    gone = missing(extra)
    if gone:
        raise QuadretargetError(
            f"{what} needs the '{extra}' extra ({', '.join(gone)} not installed): pip install"
            f" 'quadretarget[{extra}]' (from a clone: pip install -e '.[{extra}]')")
