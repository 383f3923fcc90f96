"""The roll-out stage: one file per added mass, and optionally one policy per mass fine-tuned as a curriculum."""

from __future__ import annotations

import json
from pathlib import Path

from omegaconf import OmegaConf

from legged_design.design.rollout_file import load_rollout, read_sidecar
from legged_design.paths import RunPaths
from legged_design.stages.rollout import record_rollouts
from legged_design.stages.train import run_training


def test_one_policy_per_mass_fine_tuned_lightest_first_and_skipped_when_done(make_cfg):
    cfg = make_cfg("rollout.masses=[0.0,1.0,2.0]", "rollout.fine_tune_iterations=2")
    run_training(cfg)
    root = Path(cfg.run_dir)
    summary = record_rollouts(cfg)
    assert summary["policy_per_mass"]
    for mass, parent in ((1.0, root / "train"), (2.0, RunPaths(root).mass_policy(1.0))):
        d = RunPaths(root).mass_policy(mass)
        assert RunPaths(root).recorded_policy(mass) == d
        saved = OmegaConf.load(d / "config.yaml")
        assert Path(saved.train.init_checkpoint).parent == parent  # each mass starts from the lighter one
        assert list(saved.env.domain_rand.added_mass_range) == [mass, mass]
        assert json.loads((d / "summary.json").read_text())["iterations"] == 2
    assert RunPaths(root).recorded_policy(0.0) == root / "train"
    for mass in (0.0, 1.0, 2.0):
        path = root / "rollouts" / f"mass_{mass:g}.npz"
        ro = load_rollout(path)
        assert ro.added_mass == mass and ro.tau.shape[-1] == 6
        assert read_sidecar(path)["checkpoint"] == summary["masses"][str(mass)]["checkpoint"]
    # a second call finds every policy trained and every file recorded with it
    stamps = {p: p.stat().st_mtime_ns for p in (root / "rollouts").rglob("*") if p.suffix in (".npz", ".pt")}
    record_rollouts(cfg)
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
