"""A YAML file that must hold a mapping (pipelines, experiments, worlds, parameter files), read
safely (``yaml.safe_load``: no tag makes it construct an object), with one error that names
the file and what it should have been."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def read_mapping(path: Path, what: str, error: type[Exception] = ValueError) -> dict[str, Any]:
    """The mapping in ``path``; ``error`` naming ``what`` it should have been otherwise."""
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise error(f"cannot read {what} {path}: {exc}") from exc
    if not isinstance(raw, dict):
        raise error(f"{path}: not a mapping, so not {what}")
    return raw
