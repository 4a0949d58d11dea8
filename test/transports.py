"""Which DDS transport a test's processes use."""

from __future__ import annotations


def over_udp(env: dict[str, str]) -> dict[str, str]:
    """``env`` with Fast DDS on UDP only, no shared memory. For tests that SIGKILL a node
    while its peers run on: a process killed while it holds a peer's shared-memory port lock
    stalls that peer's receipt for the lock's 1 s timeout (7 of 40 kills of a flooding
    publisher, none of 40 over UDP: bench/bench_kill_stall.py), and once in a CI run the
    controller's diagnostics never reached the test again after the simulator's kill. Over
    UDP a killed process only leaves closed sockets."""
    return {**env, "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
