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
the old callee compiled in, would still be loaded. A ``NUMBA_CACHE_DIR`` of the user's gets
the same subfolders. A subfolder is 5–10 MB; old ones can be deleted at any time.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

BASE_VARIABLE = "FWGP_NUMBA_CACHE_BASE"  # the folder the per-version folders are in, for children


def package_dirs() -> list[Path]:
    """Where the modules of fwgp_ros and sim_bridge are, found without importing them."""
    dirs = []
    for name in ("fwgp_ros", "sim_bridge"):
        spec = importlib.util.find_spec(name)
        dirs += [Path(d) for d in (spec.submodule_search_locations or [])] if spec else []
    return dirs


def kernel_sources_digest(packages: Iterable[Path]) -> str:
    """A digest of the path and text of every module in ``packages`` that defines kernels, and
    of this one, whose compile options are in every kernel (an editor's lock file or a file
    that cannot be read is no module)."""
    digest = hashlib.sha256()
    for package in packages:
        for module in sorted(package.rglob("*.py")):
            if module.name.startswith(".") or not module.is_file():
                continue
            try:
                text = module.read_bytes()
            except OSError:
                continue
            if b"@njit" in text or module.resolve() == Path(__file__).resolve():
                digest.update(module.relative_to(package.parent).as_posix().encode() + text)
    return digest.hexdigest()[:16]


def cache_base(env: Mapping[str, str]) -> Path:
    """The user's ``NUMBA_CACHE_DIR``, else the user cache folder; a ``NUMBA_CACHE_DIR`` that
    this module set in a parent process is a per-version folder of its base."""
    given, ours = env.get("NUMBA_CACHE_DIR"), env.get(BASE_VARIABLE)
    if given and ours and Path(given).parent == Path(ours):
        return Path(ours)
    if given:
        return Path(given)
    return Path(env.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "fwgp_ros" / "numba"


_base = cache_base(os.environ)
os.environ[BASE_VARIABLE] = str(_base)
os.environ["NUMBA_CACHE_DIR"] = str(_base / kernel_sources_digest(package_dirs()))

import numba  # noqa: E402 (after NUMBA_CACHE_DIR is set)

numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]  # if numba was imported before this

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
