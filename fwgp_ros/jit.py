"""The one place the package imports numba: compiled kernels are cached on disk, in a writable
user directory.

numba's ``cache=True`` writes next to the module by default, which an installed package may not
allow; then every process would compile again (seconds) instead of loading the cache
(milliseconds). ``NUMBA_CACHE_DIR`` is read when numba is first imported, so it is set here,
before that import, unless the user set it: ``$XDG_CACHE_HOME/fwgp_ros/numba``, else
``~/.cache/fwgp_ros/numba``; if numba was imported first (by a user's script), its config is
set instead, which it reads when a kernel is defined. Every compiled module imports
:func:`njit` from here.

**One cache per version of the kernels' sources**: under that folder, a subfolder named by a
digest of every module that defines kernels. numba keys a cached kernel by its own file's
time and size only, so after an update that changes a kernel another one calls (``clipped``,
``dh_forward``, the GP's prediction) but not the caller's file, the caller's cached copy, with
the old callee compiled in, would still be loaded. A subfolder is 5–10 MB; old ones can be
deleted at any time.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

PACKAGES = (Path(__file__).resolve().parent, Path(__file__).resolve().parent.parent / "sim_bridge")


def kernel_sources_digest() -> str:
    """A digest of the path and text of every module of the packages that defines kernels."""
    digest = hashlib.sha256()
    for package in PACKAGES:
        for module in sorted(package.rglob("*.py")):
            text = module.read_bytes()
            if b"@njit" in text:
                digest.update(module.relative_to(package.parent).as_posix().encode() + text)
    return digest.hexdigest()[:16]


if "NUMBA_CACHE_DIR" not in os.environ:
    _base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    os.environ["NUMBA_CACHE_DIR"] = str(Path(_base) / "fwgp_ros" / "numba"
                                        / kernel_sources_digest())

import numba  # noqa: E402 (after NUMBA_CACHE_DIR is set)

if not numba.config.CACHE_DIR:  # numba was imported before this module: tell it now
    numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]

F = TypeVar("F", bound=Callable[..., Any])

objmode = numba.objmode
KERNELS: list[Any] = []  # every kernel made by njit, for the test that warm_up loads them all


def njit(function: F) -> F:
    """Compile ``function`` in nopython mode, cached on disk. No fastmath: the kernels must
    round like the numpy references they are tested against; numpy's error model, so that a
    division by zero gives inf/NaN (handled by the callers) instead of raising."""
    kernel = numba.njit(cache=True, error_model="numpy")(function)
    KERNELS.append(kernel)
    return kernel  # type: ignore[no-any-return]
