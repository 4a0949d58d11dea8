"""YAML read safely: ``yaml.safe_load``'s types only (no tag makes it construct an object), and
for text from outside (a command, a bag's metadata, a recorded status) within a parse budget,
since a few hundred bytes of YAML aliases expand to gigabytes; and a YAML file that must hold a
mapping (pipelines, experiments, worlds, parameter files), with one error that names the file
and what it should have been."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

DATA_CHARS = 4 << 20  # the largest YAML from a file of data taken (a bag's metadata.yaml)
DATA_DEPTH = 12  # rosbag2's metadata nests 6 deep


class YamlBudgetError(yaml.YAMLError):
    """YAML beyond its parse budget: too long, too deep, or with aliases."""


class _BoundedLoader(yaml.SafeLoader):
    def __init__(self, text: str, max_depth: int) -> None:
        super().__init__(text)
        self._depth, self._max_depth = 0, max_depth

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            raise YamlBudgetError("YAML aliases are not accepted")
        self._depth += 1
        try:
            if self._depth > self._max_depth:
                raise YamlBudgetError(f"YAML nested more than {self._max_depth} levels deep")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def load_bounded(text: str, max_chars: int = DATA_CHARS, max_depth: int = DATA_DEPTH) -> Any:
    """``yaml.safe_load(text)`` within a budget of ``max_chars`` characters, ``max_depth``
    levels and no aliases; :class:`YamlBudgetError` (a ``yaml.YAMLError``) beyond it."""
    if len(text) > max_chars:
        raise YamlBudgetError(f"YAML of {len(text)} characters, more than the {max_chars} taken")
    loader = _BoundedLoader(text, max_depth)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def read_mapping(path: Path, what: str, error: type[Exception] = ValueError) -> dict[str, Any]:
    """The mapping in ``path``; ``error`` naming ``what`` it should have been otherwise."""
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise error(f"cannot read {what} {path}: {exc}") from exc
    if not isinstance(raw, dict):
        raise error(f"{path}: not a mapping, so not {what}")
    return raw
