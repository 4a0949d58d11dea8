"""The docs are held to the code: every node page's parameter table is the one generated from
the node's schema, every parameter has its row, and every relative link resolves inside the
repository (a clone has nothing outside it)."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

from fwgp_ros import docs_params
from fwgp_ros.executables import EXECUTABLES
from fwgp_ros.parameters import Param

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]
NODE_INDEX = DOCS / "nodes" / "README.md"


def page_id(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def test_every_node_schema_has_exactly_one_table() -> None:
    found: dict[str, list[str]] = {}
    for path in PAGES:
        for name in docs_params.blocks(path.read_text()):
            found.setdefault(name, []).append(page_id(path))
    schemas = docs_params.schemas()
    assert sorted(found) == sorted(schemas), "parameter blocks without a schema or vice versa"
    assert all(len(pages) == 1 for pages in found.values()), found


@pytest.mark.parametrize("path", PAGES, ids=page_id)
def test_parameter_tables_equal_the_schema(path: Path) -> None:
    tables = {name: docs_params.render(rows) for name, rows in docs_params.schemas().items()}
    text = path.read_text()
    assert docs_params.update(text, tables) == text, (
        f"{page_id(path)}: a parameter table differs from the code; "
        "run python -m fwgp_ros.docs_params")


def node_params() -> list[tuple[str, str, Path]]:
    """(executable, parameter, page) for every Param tuple found in every executable's module,
    independently of how docs_params picks them."""
    def page_of(name: str) -> Path:
        return NODE_INDEX if name == "loop" else DOCS / "nodes" / f"{name}.md"

    owners: dict[int, Path] = {}
    found = []
    modules = [("loop", "fwgp_ros.ros.periodic"), *sorted(EXECUTABLES.items())]
    modules.sort(key=lambda item: not page_of(item[0]).exists())  # the nodes first
    for name, module_name in modules:
        module = importlib.import_module(module_name)
        page = page_of(name)
        for attr in vars(module).values():
            if isinstance(attr, tuple) and attr and all(isinstance(p, Param) for p in attr):
                # a tool reusing a node's schema (fwgp_learn_offline) is documented with it
                where = page if page.exists() else owners.get(id(attr), page)
                owners.setdefault(id(attr), where)
                found += [(name, p.name, where) for p in attr]
    return found


@pytest.mark.parametrize(("executable", "param", "page"),
                         [pytest.param(*row, id=f"{row[0]}-{row[1]}") for row in node_params()])
def test_every_parameter_is_documented(executable: str, param: str, page: Path) -> None:
    assert page.exists(), f"{executable}: no page {page_id(page)} for its parameters"
    assert f"| `{param}` |" in page.read_text(), (
        f"{executable} parameter {param} missing from {page_id(page)}")


def slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    text = heading.strip().lower().replace("`", "")
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    text = unfenced(path.read_text())
    return {slug(m) for m in re.findall(r"^#+ (.+)$", text, re.MULTILINE)}


def unfenced(text: str) -> str:
    """``text`` without its fenced code blocks."""
    return re.sub(r"^```.*?^```", "", text, flags=re.MULTILINE | re.DOTALL)


def prose(text: str) -> str:
    """``text`` without code (fenced or inline), where brackets are not links."""
    return re.sub(r"`[^`\n]*`", "", unfenced(text))


def links(path: Path) -> list[str]:
    return re.findall(r"\]\(([^)\s]+)\)", prose(path.read_text()))


@pytest.mark.parametrize("path", PAGES, ids=page_id)
def test_relative_links_resolve_inside_the_repository(path: Path) -> None:
    for link in links(path):
        if re.match(r"[a-z]+:", link):
            continue  # http:, https:, mailto:
        target, _, anchor = link.partition("#")
        resolved = (path.parent / target).resolve() if target else path
        assert resolved.is_relative_to(ROOT), f"{page_id(path)}: {link} leaves the repository"
        assert resolved.exists(), f"{page_id(path)}: {link} points to nothing"
        if anchor and resolved.suffix == ".md":
            assert anchor in anchors(resolved), f"{page_id(path)}: no heading for {link}"


def test_nothing_points_outside_the_repository() -> None:
    """The files the first release linked to (../shared/…) do not exist in a clone."""
    for path in PAGES:
        for name in ("../shared", "ARCHITECTURE.md", "WAM.md", "FACTS.md"):
            assert name not in path.read_text(), f"{page_id(path)} mentions {name}"
