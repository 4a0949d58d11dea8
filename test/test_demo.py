"""The README's demo command end to end, shortened (lockstep, a few simulated seconds)."""

from __future__ import annotations

import json
from pathlib import Path

from fwgp_ros.experiments.outcomes import mm_text


def test_demo_runs_the_pipeline_and_reports(spawn, tmp_path: Path) -> None:
    bag = tmp_path / "demo_bag"
    # 20 s: the eight's 10 s window fits in the bag even when the recorder, which the lockstep
    # loop does not wait for, subscribes seconds after the demo starts counting.
    proc = spawn("-m", "fwgp_ros.demo", "--lockstep", "--duration", "20", "--window", "2",
                 "--bag", str(bag))
    assert proc.wait(timeout=240) == 0, proc.log.read_text()[-3000:]
    out = proc.log.read_text()
    assert "t=   2.0 s  RMSE(last 2 s)" in out
    assert "IK solve time" in out
    for node in ("wam_sim", "ik_optimizer", "torque_controller", "forward_model_learner"):
        assert node in out
    assert (bag / "metadata.yaml").is_file()
    assert (bag / "report" / "report.md").is_file()
    # The summary's tracking figures are the bag's, recomputed by its report.
    report = json.loads((bag / "report" / "report.json").read_text())
    (run,) = report["runs"].values()
    for part in run["segments"]:
        values = ", ".join(mm_text(w["rmse_mm"]) for w in part["windows"]) or "none full"
        assert f"from the bag, {part['name']} from {part['start']:.1f} s: RMSE per " \
               f"{part['window_s']:g} s window [mm]: {values}" in out
    assert any(part["windows"] for part in run["segments"]), "no full window in 20 s"


def test_demo_without_the_tracked_point_says_so(spawn, tmp_path: Path) -> None:
    proc = spawn("-m", "fwgp_ros.demo", "--pipeline", "sim_only", "--tracked", "ball",
                 "--duration", "2", "--no-data-timeout", "5", "--bag", str(tmp_path / "b"))
    assert proc.wait(timeout=90) == 1
    assert "no task_space/ball" in proc.log.read_text()
