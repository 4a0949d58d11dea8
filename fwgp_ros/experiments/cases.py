"""The cases of a suite: one trajectory command each, with the period that is its RMSE window."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fwgp_ros.trajectories.commander import CommandError, parse


class ExperimentError(ValueError):
    """A config that cannot run: said before anything runs."""


@dataclass(frozen=True)
class Case:
    name: str
    command: str
    period: float  # s: the case's RMSE window


def load_cases(raw: Any, where: Path) -> list[Case]:
    """The suite's cases; ExperimentError for a case without a command or a period."""
    if not isinstance(raw, dict) or not raw:
        raise ExperimentError(f"{where}: 'cases' must map case names to trajectory commands")
    cases = []
    for name, text in raw.items():
        try:
            command = parse(str(text))
        except CommandError as exc:
            raise ExperimentError(f"{where}: case {name!r}: {exc}") from exc
        period = command.get("period")
        if not isinstance(period, int | float) or not period > 0:
            raise ExperimentError(f"{where}: case {name!r} must give its period (> 0)")
        cases.append(Case(str(name), str(text), float(period)))
    return cases
