"""The README's reproduction section is the report of `quadretarget reproduce`, regenerated."""

import pytest

from quadretarget.errors import QuadretargetError
from quadretarget.eval.readme import README_BEGIN, README_END, check_readme, update_readme


def test_update_readme_replaces_only_the_marked_block(tmp_path):
    out = tmp_path / "docs" / "repro"
    out.mkdir(parents=True)
    (out / "report.md").write_text("# Title\n\n| a | b |\n\n[x](case/x.png) [web](https://example.org/x)\n"
                                   "\n## 1. Case\n\n![x](case/tracking.png)\n")
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_BEGIN}\nold table\n{README_END}\noutro\n")
    check_readme(readme)
    update_readme(readme, out)
    text = readme.read_text()
    assert text.startswith("intro\n" + README_BEGIN) and text.endswith(README_END + "\noutro\n")
    assert "old table" not in text and "# Title" not in text
    assert "| a | b |" in text and "1. Case" not in text  # the summary, not the sections
    assert "Every case's details and figures: [docs/repro/report.md](docs/repro/report.md)." in text
    assert "[x](docs/repro/case/x.png)" in text and "(https://example.org/x)" in text
    update_readme(readme, out)  # idempotent
    assert readme.read_text() == text


def test_readme_without_markers_is_refused(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("no markers\n")
    with pytest.raises(QuadretargetError, match="lacks the lines"):
        check_readme(readme)
    with pytest.raises(QuadretargetError, match="no such file"):
        check_readme(tmp_path / "none.md")
