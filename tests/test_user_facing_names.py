"""What a user reads or a program parses names what it checks by its content: no work-item
numbers ("issue 6") and no work sessions in the package's sources, presets and data, the
README and the docs (the development history is in CHANGELOG.md)."""

from __future__ import annotations

import re
from pathlib import Path

from quadretarget.eval.catalogue import DEPRECATED_MEETS_KEYS

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = re.compile(r"issue [0-9]|session", re.IGNORECASE)
SKIP_DIRS = {"__pycache__", ".pytest_cache", "site"}
# the deprecated ``meets`` keys, written for one release beside the new ones (CHANGELOG):
# the one line of code that names them, and the keys in generated summaries
ALIAS_CODE = "# deprecated alias"
ALIAS_KEY = re.compile(r'^\s*"(' + "|".join(map(re.escape, DEPRECATED_MEETS_KEYS.values()))
                       + r')": (true|false),?$')
# a line of the docs that says they are deprecated may name them, quoted
ALIAS_NAMED = re.compile("[`\"](" + "|".join(map(re.escape, DEPRECATED_MEETS_KEYS.values())) + ")[`\"]")


# the names of a library's own API (onnxruntime's InferenceSession, SessionOptions)
LIBRARY_API = re.compile(r"\b(ort\.)?(InferenceSession|SessionOptions)\b")


def _allowed(line: str) -> bool:
    if ALIAS_CODE in line or ALIAS_KEY.match(line):
        return True
    if LIBRARY_API.search(line) and not FORBIDDEN.search(LIBRARY_API.sub("", line)):
        return True
    return "deprecated" in line.lower() and not FORBIDDEN.search(ALIAS_NAMED.sub("", line))


def _text_files() -> list[Path]:
    out = [ROOT / "README.md"]
    for top in ("src", "docs"):
        for p in sorted((ROOT / top).rglob("*")):
            if not p.is_file() or SKIP_DIRS & set(p.relative_to(ROOT).parts):
                continue
            if any(part.endswith(".egg-info") for part in p.parts):
                continue  # pip's build copy of the README
            data = p.read_bytes()
            if b"\0" in data[:8192]:
                continue  # binary: pictures, arrays, the packaged policy's archive
            out.append(p)
    return out


def test_no_work_item_numbers_or_sessions_in_what_users_read():
    found = []
    for p in _text_files():
        for i, line in enumerate(p.read_text(errors="replace").splitlines(), start=1):
            if FORBIDDEN.search(line) and not _allowed(line):
                found.append(f"{p.relative_to(ROOT)}:{i}: {line.strip()[:120]}")
    assert not found, "\n".join(found)


def test_the_check_sees_what_it_looks_for(tmp_path):
    # the pattern finds both kinds, and the alias exemptions are exact
    assert FORBIDDEN.search("meets Issue 6's bars") and FORBIDDEN.search("the sixth session")
    assert ALIAS_KEY.match('      "issue 6": true,') and not ALIAS_KEY.match('"issue 6 bars": 1')
    assert _allowed("| `issue 6` | deprecated alias |") and not _allowed("deprecated: issue 6 bars")
    assert _allowed("e = ort.InferenceSession(data)") and not _allowed("InferenceSession: a session")
    assert len(_text_files()) > 100
