"""The whole pipeline end to end on the tiny preset: every stage runs, writes its outputs, and a re-run skips
finished stages."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from legged_design.stages.pipeline import run_pipeline

#: Seconds without any new or changed file in the run directory after which a running pipeline counts as hung.
HANG_S = 900


def _output_mark(root: Path) -> tuple[int, int]:
    """(number of files, newest modification time) under ``root``: changes whenever the pipeline writes."""
    count, newest = 0, 0
    for path in root.rglob("*"):
        try:
            newest = max(newest, path.stat().st_mtime_ns)
        except FileNotFoundError:  # a temporary file renamed meanwhile
            continue
        count += 1
    return count, newest


@pytest.mark.slow
def test_pipeline_runs_every_stage_and_resumes(make_cfg):
    cfg = make_cfg("design.masses=[3.0]", "rollout.masses=[0.0,3.0]", "retrain.design_mass=3.0")
    root = Path(cfg.run_dir)
    # an interrupted pipeline: only the first stages ran
    run_pipeline(cfg, only=["train", "eval-walk"])
    checkpoint = root / "train" / "model_1.pt"
    first_mtime = checkpoint.stat().st_mtime
    state = run_pipeline(cfg)
    assert checkpoint.stat().st_mtime == first_mtime  # training was not redone
    assert set(state["stages"]) == {"train", "eval-walk", "rollout", "optimize", "retrain", "velocity", "cot",
                                    "payload", "statics", "closed-loop", "report"}
    for path in ("train/eval.json", "rollouts/mass_3.npz", "design/mass_3/theta.json", "design/table1.md",
                 "retrain/pea_s0/summary.json", "retrain/baseline_s0/summary.json", "eval/velocity.json",
                 "eval/cot.json", "eval/closed_loop.json", "report/index.html", "report/report.md"):
        assert (root / path).is_file(), path
    theta = json.loads((root / "design/mass_3/theta.json").read_text())
    assert {"hip_roll", "hip_pitch", "knee", "cost", "evaluations"} <= set(theta)
    velocity = json.loads((root / "eval/velocity.json").read_text())
    assert {row["added_mass"] for row in velocity["table"]} == {0.0, 3.0}
    page = (root / "report/index.html").read_text()
    assert "Table I" in page and "Maximum forward velocity" in page


@pytest.mark.slow
def test_pipeline_killed_mid_stage_resumes_without_redoing_finished_stages(tmp_path):
    """SIGKILL the real ``python -m legged_design.stages.pipeline`` process while it retrains, run it again: the
    finished stages are skipped untouched, the killed stage resumes from its checkpoints, and the pipeline
    completes."""
    root = tmp_path / "run"
    cmd = [sys.executable, "-m", "legged_design.stages.pipeline", "preset=tiny", f"run_dir={root}",
           "design.masses=[3.0]", "rollout.masses=[0.0,3.0]", "retrain.design_mass=3.0",
           "retrain.max_iterations=400", "retrain.variants=[pea]"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    retrain_dir = root / "retrain" / "pea_s0"
    # wait for retraining to checkpoint; no time limit on the stages before it, only a guard against a hang
    last_output, quiet = _output_mark(root), time.monotonic()
    try:
        while not (retrain_dir / "model_3.pt").is_file():
            assert proc.poll() is None, "the pipeline ended before it could be killed mid-stage"
            mark = _output_mark(root)
            if mark != last_output:
                last_output, quiet = mark, time.monotonic()
            assert time.monotonic() - quiet < HANG_S, f"the pipeline wrote nothing for {HANG_S} s: it hangs"
            time.sleep(0.1)
    finally:
        proc.kill()
        proc.wait()
    state = json.loads((root / "pipeline.json").read_text())["stages"]
    assert {"train", "optimize"} <= set(state) and "retrain" not in state  # killed inside retrain
    finished = {p: p.stat().st_mtime_ns for p in [*(root / "train").glob("model_*.pt"),
                                                 *(root / "rollouts").glob("*.npz"),
                                                 root / "design/mass_3/history.jsonl"]}
    history_lines = (root / "design/mass_3/history.jsonl").read_text().splitlines()
    first_checkpoint = (retrain_dir / "model_0.pt").stat().st_mtime_ns

    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    for stage in ("train", "eval-walk", "rollout", "optimize"):
        assert f"[pipeline] {stage}: done before" in out.stdout
    assert "[retrain/pea_s0] resuming from" in out.stdout
    assert {p: p.stat().st_mtime_ns for p in finished} == finished
    assert (root / "design/mass_3/history.jsonl").read_text().splitlines() == history_lines
    assert (retrain_dir / "model_0.pt").stat().st_mtime_ns == first_checkpoint
    progress = [json.loads(line)["iteration"] for line in (retrain_dir / "progress.jsonl").read_text().splitlines()]
    assert progress == list(range(400))  # no iteration lost or logged twice
    state = json.loads((root / "pipeline.json").read_text())["stages"]
    assert all(state[s]["done"] for s in ("retrain", "velocity", "cot", "closed-loop", "report"))
