"""Which code produced a result, so that every published figure can name it.

In a git checkout: the commit, with ``+dirty.<hash>`` when tracked files differ from it (the
hash of that diff, so two different uncommitted states never pass for one). Installed without
git: the package's version. The runner writes it into every summary and a suite's
fingerprints, so ``--resume`` never mixes runs of two codes.
"""

from __future__ import annotations

import hashlib
import subprocess
from functools import cache
from importlib import metadata

from fwgp_ros.share import PACKAGE, SOURCE_ROOT

GIT_TIMEOUT = 10.0  # s


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(SOURCE_ROOT), *args], capture_output=True,
                          check=True, timeout=GIT_TIMEOUT).stdout.decode("utf-8", "replace")


@cache
def code_revision() -> str:
    """The commit (``+dirty.<hash>``) of the checkout this code runs from, else
    ``fwgp_ros <version>``."""
    if (SOURCE_ROOT / ".git").exists():
        try:
            commit = _git("rev-parse", "--short=7", "HEAD").strip()
            diff = _git("diff", "HEAD", "--binary")
        except (OSError, subprocess.SubprocessError):
            pass
        else:
            if not diff:
                return commit
            return f"{commit}+dirty.{hashlib.sha256(diff.encode()).hexdigest()[:8]}"
    try:
        return f"{PACKAGE} {metadata.version(PACKAGE)}"
    except metadata.PackageNotFoundError:
        return f"{PACKAGE} (unknown version)"
