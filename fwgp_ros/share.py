"""Where the package's data files (config, experiments, MJCF models) are, in every install mode.

Installed by colcon (plain or ``--symlink-install``) or apt, the data sits in the package's share
directory, found through the ament index (``AMENT_PREFIX_PATH``, set by ``setup.bash``): the
Python modules are in ``site-packages``, nowhere near it. Run from a source checkout (the
``./fwgp`` venv's editable install, or a symlinked build) the data is the checkout's own, so an
edit to ``config/`` takes effect at once and a sourced workspace's older copy never shadows it.
Every lookup of a data file goes through this module.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

PACKAGE = "fwgp_ros"
SOURCE_ROOT = Path(__file__).resolve().parent.parent  # the checkout, if this is one


class DataNotFoundError(FileNotFoundError):
    """Neither a source checkout nor an installed share directory holds the package's data."""


def _is_checkout(root: Path) -> bool:
    return (root / "package.xml").is_file() and (root / "config").is_dir()


def share_dir() -> Path:
    """The folder holding ``config/`` (and ``models/`` installed); DataNotFoundError if none."""
    if _is_checkout(SOURCE_ROOT):
        return SOURCE_ROOT
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError as exc:
        raise DataNotFoundError(
            f"{PACKAGE} is not run from a source checkout and ament_index_python is missing, so "
            "its share directory cannot be found") from exc
    try:
        return Path(get_package_share_directory(PACKAGE))
    except (PackageNotFoundError, OSError) as exc:  # OSError: AMENT_PREFIX_PATH unset
        raise DataNotFoundError(
            f"cannot find the share directory of {PACKAGE} ({exc}); source the workspace's "
            "install/setup.bash first") from exc


def config_dir() -> Path:
    """``config/``: pipelines.yaml and the nodes' parameter files."""
    return share_dir() / "config"


def experiments_dir() -> Path:
    """``config/experiments/``: the configs ``fwgp_experiment`` runs by name."""
    return config_dir() / "experiments"


def models_dir() -> Path:
    """The MJCF models: ``share/fwgp_ros/models`` installed, ``sim_bridge/models`` in a checkout
    (where ``python -m sim_bridge.mjcf`` writes them)."""
    root = share_dir()
    return root / "sim_bridge" / "models" if root == SOURCE_ROOT else root / "models"


def udp_loopback_env() -> dict[str, str]:
    """Environment variables that put a process's Fast DDS on UDP over the loopback only, no
    shared memory (``config/fastdds_udp_localhost.xml``), for nodes that may be killed while
    their peers run on. Discovery is left to the profile (``SYSTEM_DEFAULT``): under
    ``LOCALHOST`` rmw_fastrtps sets transports of its own, shared memory included, whatever
    the profile or ``FASTDDS_BUILTIN_TRANSPORTS`` say."""
    return {"FASTRTPS_DEFAULT_PROFILES_FILE": str(config_dir() / "fastdds_udp_localhost.xml"),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"}


def python_path_first(path: Path, env: Mapping[str, str] = os.environ) -> dict[str, str]:
    """``env`` with ``path`` first on ``PYTHONPATH`` (what was there kept after it: a sourced
    ROS install finds rclpy through it), so that a child process imports the package from
    ``path`` — another checkout, an install — and not from this one."""
    rest = env.get("PYTHONPATH")
    return {**env, "PYTHONPATH": os.pathsep.join(filter(None, (str(path), rest)))}
