"""The whole pipeline end to end on the tiny preset: every stage runs, writes its outputs, and a re-run skips
finished stages."""

from __future__ import annotations

import json
from pathlib import Path

from legged_design.stages.pipeline import run_pipeline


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
                                    "closed-loop", "report"}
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
