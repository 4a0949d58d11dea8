"""Short command-line runs of the package's Python entry points, several at a time.

Such a run is mostly interpreter start-up and imports (about a second of CPU), so a test that
makes many of them runs them side by side: the cores share the start-ups, and each run is
still judged by its own exit code and output."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor

AT_ONCE = 4  # runs in flight: two per core keeps both cores busy while one waits on I/O


def run_python(argvs: Sequence[Sequence[str]], env: Mapping[str, str] | None = None,
               timeout: float = 120.0) -> list[subprocess.CompletedProcess[str]]:
    """``python <argv>`` for each argv, output captured, results in the order given; a run
    that outlives ``timeout`` is killed and comes back with exit code -9 and a stderr that
    says so (so that only its own case fails)."""
    def run(argv: Sequence[str]) -> subprocess.CompletedProcess[str]:
        command = [sys.executable, *argv]
        try:
            return subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                                  env=None if env is None else dict(env))
        except subprocess.TimeoutExpired as exc:  # its output may come back as bytes
            out = exc.stdout.decode(errors="replace") if isinstance(exc.stdout, bytes) else ""
            return subprocess.CompletedProcess(command, -9, out, f"timed out after {timeout} s")

    with ThreadPoolExecutor(AT_ONCE) as pool:
        return list(pool.map(run, argvs))
