"""The parameter tables of the node docs, rendered from the nodes' own schemas.

Each node declares its parameters once, as ``Param`` lists (``PARAMS`` in its schema module,
:mod:`fwgp_ros.schemas`; the string-array ones in ``LIST_PARAMS``); the docs must not drift
from them, so their tables are generated. ``python -m fwgp_ros.docs_params`` rewrites every
block between ``<!-- params:NAME -->`` and ``<!-- /params -->`` in ``docs/``; ``--check`` only
reports the blocks that differ (``test/test_docs.py`` runs the same check). Importing this
module imports no rclpy: it reads the schemas, not the node modules.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Any

from fwgp_ros.executables import EXECUTABLES
from fwgp_ros.parameters import (
    LARGEST,
    OPEN_BELOW,
    RANGES,
    Param,
    declared_range,
    element_constraints,
)
from fwgp_ros.schemas import SCHEMAS, list_params_of, params_of
from fwgp_ros.schemas.loop import LOOP_PARAMS

LOOP = "loop"  # the block name of the parameters every looping node shares
BLOCK = re.compile(r"(<!-- params:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /params -->)",
                   re.DOTALL)
DOCS = Path(__file__).resolve().parent.parent / "docs"


Row = tuple[str, str, str, str, str]  # name, default, range, live, description


def schemas() -> dict[str, list[Row]]:
    """Block name → rows: every node executable, plus ``loop``."""
    out = {LOOP: [_row(p) for p in LOOP_PARAMS]}
    for name in EXECUTABLES:
        if name not in SCHEMAS:
            continue  # a command-line tool, not a node
        rows = [_row(p) for p in params_of(name)]
        rows += [(n, "unset", "", "", text) for n, text in list_params_of(name).items()]
        out[name] = rows
    return out


def _row(p: Param) -> Row:
    return (p.name, format_value(p.default), range_text(p), "yes" if p.live else p.fixed,
            p.description)


def range_text(p: Param) -> str:
    """The declared range as ``ros2 param describe`` shows it, '' if none."""
    bounds = declared_range(p)
    if bounds is None:
        return element_constraints(p)
    low, high = bounds
    open_below = any(c in OPEN_BELOW and RANGES[c][0] == low for c in p.checks)
    if high == LARGEST:
        return f"> {low:g}" if open_below else f"≥ {low:g}"
    return f"{'(' if open_below else '['}{low:g}, {high:g}]"


def format_value(value: Any) -> str:
    """A default as it is written in a parameter file or with ``-p name:=value``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '""' if value == "" else value
    if isinstance(value, list | tuple):
        items = [format_value(v) for v in value]
        if len(items) > 1 and len(set(items)) == 1:
            return f"[{items[0]}] × {len(items)}"
        return "[" + ", ".join(items) + "]"
    return repr(value)


def render(rows: list[Row]) -> str:
    """The Markdown table of ``rows``; "live": settable with ``ros2 param set``, or why it is
    read-only (a key of :data:`fwgp_ros.parameters.READ_ONLY_REASONS`)."""
    lines = ["| parameter | default | range | live | description |", "|---|---|---|---|---|"]
    lines += [f"| `{n}` | `{d}` | {r} | {live} | {_escaped(text)} |"
              for n, d, r, live, text in rows]
    return "\n".join(lines) + "\n"


def _escaped(text: str) -> str:
    return text.replace("|", "\\|")


def update(text: str, tables: dict[str, str]) -> str:
    """``text`` with every parameter block replaced by its generated table."""

    def replace(match: re.Match[str]) -> str:
        name = match["name"]
        if name not in tables:
            raise KeyError(f"no parameter schema named {name!r} (known: {sorted(tables)})")
        return match.group(1) + tables[name] + match.group(4)

    return BLOCK.sub(replace, text)


def blocks(text: str) -> list[str]:
    """The names of the parameter blocks in ``text``."""
    return [m["name"] for m in BLOCK.finditer(text)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("docs", nargs="?", type=Path, default=DOCS, help="docs folder")
    parser.add_argument("--check", action="store_true",
                        help="change nothing; exit 1 if a table differs from the schema")
    args = parser.parse_args(argv)
    tables = {name: render(rows) for name, rows in schemas().items()}
    stale = []
    for path in sorted(args.docs.rglob("*.md")):
        text = path.read_text()
        new = update(text, tables)
        if new != text:
            stale.append(path)
            if not args.check:
                path.write_text(new)
    for path in stale:
        print(f"{'stale' if args.check else 'updated'}: {path}")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
