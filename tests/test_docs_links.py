"""The README and docs/ link to each other's sections: every relative link must name a file that exists and,
after `#`, a heading of that file (GitHub's anchor of it)."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.MULTILINE | re.DOTALL)


def anchor(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped (hyphens and underscores kept), spaces as
    hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    text = FENCE.sub("", path.read_text())
    return {anchor(m.group(1)) for m in re.finditer(r"^#+\s+(.+)$", text, re.MULTILINE)}


def relative_links(path: Path) -> list[str]:
    text = FENCE.sub("", path.read_text())
    return [t for t in LINK.findall(text) if not re.match(r"[a-z]+:", t)]


def broken_links(path: Path) -> list[str]:
    broken = []
    for target in relative_links(path):
        file, _, section = target.partition("#")
        linked = (path.parent / file).resolve() if file else path
        if not linked.is_file() or (section and section not in anchors(linked)):
            broken.append(target)
    return broken


DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("path", DOCUMENTS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(path):
    assert broken_links(path) == []


def test_the_readme_links_to_the_measurements():
    assert "docs/four_settings.md" in relative_links(ROOT / "README.md")


def test_anchor_follows_github():
    assert anchor("The four settings: `make table`") == "the-four-settings-make-table"
    assert anchor("Representations: where text and image part") == "representations-where-text-and-image-part"


def test_a_broken_link_is_found(tmp_path):
    (tmp_path / "a.md").write_text("# Top\n\nsee [b](b.md#missing), [top](#top), [c](c.md)\n")
    (tmp_path / "b.md").write_text("# Present\n\n```\n# not a heading\n```\n")
    assert broken_links(tmp_path / "a.md") == ["b.md#missing", "c.md"]
