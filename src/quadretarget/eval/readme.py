"""The README's reproduction section: the ``reproduce`` report's summary (its table and the
bars' lines, up to the first case's section), put between two marker lines, with a link to
the whole report (every case's details and figures)."""

from __future__ import annotations

import os
import re
from pathlib import Path

from quadretarget.errors import QuadretargetError
from quadretarget.fileio import write_text_atomic

README_BEGIN = "<!-- reproduce:begin -->"
README_END = "<!-- reproduce:end -->"


def check_readme(readme: str | Path | None) -> Path | None:
    """``--readme``: None, or an existing file holding both marker lines (checked before
    anything runs)."""
    if readme is None:
        return None
    path = Path(readme)
    if not path.is_file():
        raise QuadretargetError(f"--readme {path}: no such file")
    text = path.read_text(encoding="utf-8")
    if README_BEGIN not in text or README_END not in text.split(README_BEGIN, 1)[1]:
        raise QuadretargetError(f"--readme {path} lacks the lines {README_BEGIN} ... {README_END}")
    return path


def update_readme(readme: Path, out: Path) -> None:
    """Replace the block between the markers of ``readme`` with the summary of
    ``out/report.md`` (its lines before the first section heading, the report's title
    dropped) and a link to the whole report; links made relative to the README."""
    report = (out / "report.md").read_text(encoding="utf-8").splitlines()
    rel = Path(os.path.relpath(out.resolve(), readme.resolve().parent)).as_posix()
    body = []
    for line in report[1:]:  # the report's own title is dropped
        if line.startswith("#"):
            break  # the cases' sections: in the whole report
        body.append(re.sub(r"\]\((?!https?:|/)([^)]+)\)", lambda m: f"]({rel}/{m.group(1)})", line))
    body = [*"\n".join(body).strip().splitlines(), "",
            f"Every case's details and figures: [{rel}/report.md]({rel}/report.md)."]
    text = readme.read_text(encoding="utf-8")
    head, rest = text.split(README_BEGIN, 1)
    tail = rest.split(README_END, 1)[1]
    new = head + README_BEGIN + "\n" + "\n".join(body).strip() + "\n" + README_END + tail
    write_text_atomic(readme, new)
