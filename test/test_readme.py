"""The README is the user's manual: every executable and every parameter is in it."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from fwgp_ros.executables import EXECUTABLES
from fwgp_ros.ros.params import Param

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()


@pytest.mark.parametrize("name", sorted(EXECUTABLES))
def test_every_executable_is_documented(name: str) -> None:
    assert f"`{name}`" in README


def node_params() -> list[tuple[str, str]]:
    found = []
    modules = [*sorted(EXECUTABLES.items()), ("every loop", "fwgp_ros.ros.periodic")]
    for name, module_name in modules:
        module = importlib.import_module(module_name)
        for attr in vars(module).values():
            if isinstance(attr, tuple) and attr and all(isinstance(p, Param) for p in attr):
                found += [(name, p.name) for p in attr]
    return found


@pytest.mark.parametrize(("executable", "param"), node_params())
def test_every_parameter_is_documented(executable: str, param: str) -> None:
    assert f"| `{param}` |" in README, f"{executable} parameter {param} missing from README"
