"""Which DDS transport a test's processes use."""

from __future__ import annotations

from fwgp_ros.share import udp_loopback_env


def over_udp(env: dict[str, str]) -> dict[str, str]:
    """``env`` with Fast DDS on UDP over the loopback only, no shared memory. For tests that
    SIGKILL a node while its peers run on: a process killed while it holds a peer's
    shared-memory port lock stalls that peer's receipt for the lock's 1 s timeout (7 of 40
    kills of a flooding publisher, none of 40 over UDP: bench/bench_kill_stall.py). The suite's
    LOCALHOST discovery is replaced (test_faults.py checks that no shared memory is mapped)."""
    return {**env, **udp_loopback_env()}
