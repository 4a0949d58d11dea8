"""Which code produced a result, so that every published figure can name it.

:func:`code_revision` names it for a reader: in a git checkout the commit, with
``+dirty.<hash>`` when tracked files differ from it; installed without git, the package's
version. :func:`code_fingerprint` is what a suite's ``--resume`` compares: a hash of what can
change a run's figures — the code, its configs and dependencies (:data:`CODE_PATHS`) as
committed, plus their uncommitted changes and untracked files — so a docs-only commit keeps the
finished runs and any change to the code makes them again. When git fails midway the
fingerprint is unique to the process, so nothing is kept rather than something wrong.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import uuid
from functools import cache
from importlib import metadata

from fwgp_ros.share import PACKAGE, SOURCE_ROOT

GIT_TIMEOUT = 10.0  # s
CODE_PATHS = ("fwgp_ros", "sim_bridge", "config", "requirements", "setup.py", "setup.cfg",
              "package.xml")
# Plain output whatever the user's git config says: no external diff, no textconv, no colour.
DIFF = ("diff", "--no-ext-diff", "--no-textconv", "--no-color", "--binary", "HEAD")


def _git(*args: str) -> bytes:
    env = {k: v for k, v in os.environ.items() if k not in ("GIT_DIR", "GIT_WORK_TREE")}
    return subprocess.run(["git", "-C", str(SOURCE_ROOT), *args], capture_output=True,
                          check=True, timeout=GIT_TIMEOUT, env=env).stdout


def _digest(*parts: bytes) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(len(part).to_bytes(8, "little") + part)
    return h.hexdigest()[:8]


def _version() -> str:
    try:
        return f"{PACKAGE} {metadata.version(PACKAGE)}"
    except metadata.PackageNotFoundError:
        return f"{PACKAGE} (unknown version)"


def _in_git() -> bool:
    return (SOURCE_ROOT / ".git").exists()


@cache
def code_revision() -> str:
    """The commit (``+dirty.<hash>``) of the checkout this code runs from, else
    ``fwgp_ros <version>``."""
    if not _in_git():
        return _version()
    try:
        commit = _git("rev-parse", "--short=7", "HEAD").decode().strip()
    except (OSError, subprocess.SubprocessError, UnicodeDecodeError):
        return _version()
    try:
        diff = _git(*DIFF)
    except (OSError, subprocess.SubprocessError):
        return f"{commit}+dirty.unknown"
    return f"{commit}+dirty.{_digest(diff)}" if diff else commit


@cache
def code_fingerprint() -> str:
    """A hash of the code that decides a run's figures (module docstring)."""
    if not _in_git():
        return _version()
    try:
        trees = _git("rev-parse", *(f"HEAD:{path}" for path in CODE_PATHS))
        diff = _git(*DIFF, "--", *CODE_PATHS)
        untracked = _git("ls-files", "-z", "--others", "--exclude-standard", "--", *CODE_PATHS)
        contents = [(SOURCE_ROOT / name.decode()).read_bytes()
                    for name in untracked.split(b"\0") if name]
    except (OSError, subprocess.SubprocessError, UnicodeDecodeError):
        return f"unknown-{uuid.uuid4().hex}"  # matches no earlier run: they are made again
    return _digest(trees, diff, untracked, *contents)
