"""A SIGTERM always ends a loop that waits on the stop flag, wherever in the wait it lands."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading

ROUNDS = 30
GIVE_UP = 20.0  # s: a hung child is killed, so its readline ends and the test fails
# A child that waits on a fresh flag in the tightest loop, ROUNDS times, one SIGTERM a round.
# With a threading.Event as the flag about half the rounds deadlock in the handler.
CHILD = f"""
import sys
from fwgp_ros.signals import stop_on_signals
for _ in range({ROUNDS}):
    stop = stop_on_signals()
    print("waiting", flush=True)
    while not stop.wait(0.0):
        pass
print("done", flush=True)
"""


def test_every_sigterm_ends_a_tight_wait_loop() -> None:
    child = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE, text=True)
    watchdog = threading.Timer(GIVE_UP, child.kill)
    watchdog.start()
    try:
        for _ in range(ROUNDS):
            assert child.stdout.readline() == "waiting\n"
            child.send_signal(signal.SIGTERM)
        assert child.stdout.readline() == "done\n"
        assert child.wait(timeout=10) == 0
    finally:
        watchdog.cancel()
        child.kill()
        child.wait()


# A node whose teardown hangs (as rcl's node destruction now and then does in Fast DDS).
HANGING = """
import time
from rclpy.node import Node
from fwgp_ros.ros.runner import run_node

class Hanging(Node):
    def loop_nodes(self):
        return [self]

    def run(self, executor, stop):
        print("running", flush=True)
        stop.wait(30.0)

    def destroy_node(self):
        time.sleep(60.0)

raise SystemExit(run_node(lambda: Hanging("hanging"), "hanging", []))
"""


def test_a_node_whose_teardown_hangs_still_exits_before_a_bringups_sigkill(
        ros_env: dict[str, str]) -> None:
    from fwgp_ros.ros.runner import HUNG_EXIT_S

    child = subprocess.Popen([sys.executable, "-c", HANGING], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=ros_env)
    try:
        assert child.stdout.readline() == "running\n"
        child.send_signal(signal.SIGTERM)
        assert child.wait(timeout=HUNG_EXIT_S + 5.0) == 0  # not the 60 s of the hang
        assert "teardown hung" in child.stderr.read()
    finally:
        child.kill()
        child.wait()
