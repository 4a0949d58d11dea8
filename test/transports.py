"""Which DDS transport a test's processes use."""

from __future__ import annotations

from fwgp_ros.share import config_dir

UDP_PROFILE = config_dir() / "fastdds_udp_localhost.xml"


def over_udp(env: dict[str, str]) -> dict[str, str]:
    """``env`` with Fast DDS on UDP over the loopback only, no shared memory. For tests that
    SIGKILL a node while its peers run on: a process killed while it holds a peer's
    shared-memory port lock stalls that peer's receipt for the lock's 1 s timeout (7 of 40
    kills of a flooding publisher, none of 40 over UDP: bench/bench_kill_stall.py). Through
    the profile: under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (the suite's) rmw_fastrtps adds
    shared memory whatever FASTDDS_BUILTIN_TRANSPORTS says, so the profile needs
    SYSTEM_DEFAULT (test_faults.py checks that no shared memory is mapped)."""
    return {**env, "FASTRTPS_DEFAULT_PROFILES_FILE": str(UDP_PROFILE),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"}
