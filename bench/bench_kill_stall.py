"""How long a SIGKILLed publisher stalls a subscriber's other streams, per DDS transport
(docs/architecture.md; a measurement, not a test).

A steady publisher (200 Hz) and a flooding one (as fast as it can) feed this process; the
flooding one is SIGKILLed ``--kills`` times, each at a random moment, and each kill's longest
gap in the steady stream over the next 1.5 s is taken. With shared memory a publisher killed
while it holds the subscriber's port lock leaves that lock to Fast DDS's timeout; over UDP a
killed process leaves only closed sockets.

    ./fwgp run bench.bench_kill_stall --kills 40
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np

from fwgp_ros.share import udp_loopback_env

# The environment of each: rmw_fastrtps's own on this host (shared memory + UDP); UDP on the
# loopback only
TRANSPORTS = {"shm": {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, "udp": udp_loopback_env()}
STEADY_HZ = 200.0
STALL = 0.5  # s: a gap in the steady stream this long counts as a stall


def publish(topic: str, rate: float) -> None:
    """The child: publish 7 doubles on ``topic`` at ``rate`` Hz (0: as fast as it can)."""
    import rclpy
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = rclpy.create_node(f"bench_{topic}")
    pub = node.create_publisher(Float64MultiArray, topic, 10)
    msg = Float64MultiArray(data=[1.0] * 7)
    while True:
        pub.publish(msg)
        if rate > 0:
            time.sleep(1.0 / rate)


def measure(kills: int, transport: dict[str, str], domain: int) -> list[float]:
    """The longest gap [s] in the steady stream after each kill."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray

    os.environ["ROS_DOMAIN_ID"] = str(domain)  # this process's participant, and its children
    os.environ.update(transport)
    env = dict(os.environ)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("bench_kill_stall", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    steady: list[float] = []
    flood = [0]
    node.create_subscription(Float64MultiArray, "steady",
                             lambda _: steady.append(time.monotonic()), 10)
    node.create_subscription(Float64MultiArray, "flood",
                             lambda _: flood.__setitem__(0, flood[0] + 1), 10)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    def child(topic: str, rate: float) -> subprocess.Popen[bytes]:
        return subprocess.Popen([sys.executable, "-m", "bench.bench_kill_stall", "--publish",
                                 topic, str(rate)], env=env)

    steady_pub = child("steady", STEADY_HZ)
    gaps = []
    try:
        spin(2.0)
        for _ in range(kills):
            flooder = child("flood", 0.0)
            flood[0] = 0
            matched_by = time.monotonic() + 30.0
            while flood[0] < 1000:  # matched and flooding
                if time.monotonic() > matched_by:
                    raise SystemExit("bench_kill_stall: the flooding publisher never matched")
                spin(0.05)
            spin(random.uniform(0.0, 0.3))
            flooder.send_signal(signal.SIGKILL)
            flooder.wait()
            killed = time.monotonic()
            spin(1.5)
            stamps = [killed, *(t for t in steady if t > killed), time.monotonic()]
            gaps.append(float(np.max(np.diff(stamps))))
    finally:
        steady_pub.kill()
        steady_pub.wait()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    return gaps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--kills", type=int, default=40)
    parser.add_argument("--transport", choices=TRANSPORTS, help=argparse.SUPPRESS)
    parser.add_argument("--publish", nargs=2, metavar=("TOPIC", "RATE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        publish(args.publish[0], float(args.publish[1]))
    elif args.transport:
        domain = 90 + list(TRANSPORTS).index(args.transport)
        gaps = np.array(measure(args.kills, TRANSPORTS[args.transport], domain))
        print(f"{args.transport:4s} {args.kills} kills: {int(np.sum(gaps > STALL))} stalled "
              f"> {STALL} s; longest gap after a kill p50 {1e3 * np.median(gaps):.0f} ms, "
              f"max {1e3 * gaps.max():.0f} ms", flush=True)
    else:  # each transport in a process of its own: a participant reads it at its creation
        for transport in TRANSPORTS:
            subprocess.run([sys.executable, "-m", "bench.bench_kill_stall", "--kills",
                            str(args.kills), "--transport", transport], check=True)


if __name__ == "__main__":
    main()
