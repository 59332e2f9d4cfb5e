"""The README and docs/: every relative link reaches a file (and a heading, when it names one),
every page the docs index promises exists, and the committed pictures stay small."""

import re
from pathlib import Path

import matplotlib.image
import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]
LAB_PAGES = ["lab1-kinematics.md", "lab2-velocity.md", "lab3-trajectory.md",
             "lab4-fixed-point.md", "lab5-bell.md"]
# Markdown links and images: [text](target) or ![alt](target).
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
# The pictures are committed: each must stay this small.
MAX_PICTURE_BYTES = 150_000


def _anchor(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"(?ms)^```.*?^```", "", page.read_text())
    return {_anchor(line.lstrip("#")) for line in text.splitlines() if line.startswith("#")}


def _links(page: Path) -> list[str]:
    text = re.sub(r"(?ms)^```.*?^```", "", page.read_text())
    return [target for target in LINK.findall(text) if "://" not in target]


def test_anchor_rule():
    assert _anchor("The most strikes possible: the strike bound") == (
        "the-most-strikes-possible-the-strike-bound")
    assert _anchor("The report's figures") == "the-reports-figures"


@pytest.mark.parametrize("page", PAGES, ids=lambda page: page.relative_to(ROOT).as_posix())
def test_relative_links_resolve(page):
    for target in _links(page):
        path_part, _, anchor = target.partition("#")
        linked = (page.parent / path_part).resolve() if path_part else page
        assert linked.exists(), f"{page.name}: link to {target}: no such file"
        if anchor:
            assert linked.suffix == ".md", f"{page.name}: anchor on a non-page {target}"
            assert anchor in _anchors(linked), f"{page.name}: {target}: no such heading"


def test_index_links_every_page():
    index_links = {target.partition("#")[0] for target in _links(DOCS / "README.md")}
    for name in [*LAB_PAGES, "arm.md", "original-reports.md"]:
        assert (DOCS / name).exists(), name
        assert name in index_links, f"docs/README.md does not link {name}"


def test_readme_links_each_lab_page():
    readme_links = {target.partition("#")[0] for target in _links(ROOT / "README.md")}
    for name in LAB_PAGES:
        assert f"docs/{name}" in readme_links, name


def test_pictures_are_small_pngs():
    pictures = [target for target in _links(ROOT / "README.md") if target.endswith(".png")]
    assert len(pictures) >= 2
    for target in pictures:
        path = ROOT / target
        assert path.stat().st_size <= MAX_PICTURE_BYTES, (target, path.stat().st_size)
        image = matplotlib.image.imread(path)
        # A picture, not a blank: wide enough to read, more than one colour.
        assert image.shape[1] >= 600, (target, image.shape)
        assert float(image[..., :3].std()) > 0.02, target

