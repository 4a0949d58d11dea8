"""The README is the landing page: every executable is in it, with a link to where it is
documented, and every page of docs/ is one click away. The reference itself lives in docs/
(test_docs.py holds it to the code)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from fwgp_ros.executables import EXECUTABLES

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
LINKS = {m.split("#")[0] for m in re.findall(r"\]\(([^)\s]+)\)", README)}


@pytest.mark.parametrize("name", sorted(EXECUTABLES))
def test_every_executable_is_documented(name: str) -> None:
    row = next((line for line in README.splitlines() if line.startswith(f"| `{name}` |")), None)
    assert row is not None, f"{name} has no row in the README's table of executables"
    assert re.search(r"\]\(docs/[^)]+\)", row), f"{name}'s row links to no docs page"


@pytest.mark.parametrize("page", sorted(p.relative_to(ROOT).as_posix()
                                        for p in (ROOT / "docs").glob("*.md")))
def test_every_docs_page_is_linked_from_the_readme(page: str) -> None:
    assert page in LINKS, f"README does not link to {page}"


def test_the_node_index_links_to_every_node_page() -> None:
    index = (ROOT / "docs" / "nodes" / "README.md").read_text()
    for page in sorted((ROOT / "docs" / "nodes").glob("*.md")):
        if page.name != "README.md":
            assert f"]({page.name})" in index, f"docs/nodes/README.md does not link {page.name}"


def test_the_readme_is_a_landing_page() -> None:
    """About 150 lines (issue 18): the manual is in docs/, not here."""
    assert len(README.splitlines()) <= 180
