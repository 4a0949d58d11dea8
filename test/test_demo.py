"""The README's demo command end to end, shortened (lockstep, a few simulated seconds)."""

from __future__ import annotations

from pathlib import Path


def test_demo_runs_the_pipeline_and_reports(spawn, tmp_path: Path) -> None:
    bag = tmp_path / "demo_bag"
    proc = spawn("-m", "fwgp_ros.demo", "--lockstep", "--duration", "4", "--window", "2",
                 "--bag", str(bag))
    assert proc.wait(timeout=240) == 0, proc.log.read_text()[-3000:]
    out = proc.log.read_text()
    assert "t=   2.0 s  RMSE(last 2 s)" in out
    assert "RMSE over" in out and "IK solve time" in out
    for node in ("wam_sim", "ik_optimizer", "torque_controller", "forward_model_learner"):
        assert node in out
    assert (bag / "metadata.yaml").is_file()
    assert (bag / "report" / "report.md").is_file()


def test_demo_without_the_tracked_point_says_so(spawn, tmp_path: Path) -> None:
    proc = spawn("-m", "fwgp_ros.demo", "--pipeline", "sim_only", "--tracked", "ball",
                 "--duration", "2", "--no-data-timeout", "5", "--bag", str(tmp_path / "b"))
    assert proc.wait(timeout=90) == 1
    assert "no task_space/ball" in proc.log.read_text()
