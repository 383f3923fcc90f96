"""Independent runs side by side (legged_design.run_pool): the same checkpoints as alone, logs per run, and a
failing run that names itself and stops its siblings."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import torch
from omegaconf import DictConfig

from legged_design.paths import RunPaths
from legged_design.run_pool import Job, RunFailedError, run_jobs
from legged_design.training import run_training


def train(cfg: DictConfig, name: str) -> dict:
    return run_training(cfg, stage=name)


def fail_or_sleep(cfg: DictConfig, name: str) -> dict:
    if name == "bad":
        raise ValueError("this run cannot train")
    time.sleep(120)  # a sibling still training when the bad one fails
    return {"slept": True}


def _jobs(make_cfg, root: Path) -> list[Job]:
    jobs = []
    for seed in (0, 1):
        cfg = make_cfg(f"run_dir={root}", f"seed={seed}", "selection.enabled=false", "train.max_iterations=2")
        name = f"run_s{seed}"
        jobs.append(Job(name, train, cfg, RunPaths.of(cfg).stage_dir(name), 2))
    return jobs


def _weights(path: Path) -> dict[str, torch.Tensor]:
    saved = torch.load(path, weights_only=False)
    return {f"{k}.{kk}": v for k in ("actor_state_dict", "critic_state_dict") for kk, v in saved[k].items()}


def test_runs_side_by_side_give_the_checkpoints_they_give_one_after_the_other(make_cfg, tmp_path):
    alone = run_jobs(_jobs(make_cfg, tmp_path / "alone"), workers=1, threads=1, label="test")
    pooled = run_jobs(_jobs(make_cfg, tmp_path / "pooled"), workers=2, threads=1, label="test")
    assert list(alone) == list(pooled) == ["run_s0", "run_s1"]
    for name in alone:
        assert pooled[name]["iterations"] == alone[name]["iterations"] == 2
        a, b = tmp_path / "alone" / name, tmp_path / "pooled" / name
        last = sorted(a.glob("model_*.pt"))[-1].name
        wa, wb = _weights(a / last), _weights(b / last)
        assert wa.keys() == wb.keys()
        for key in wa:
            assert torch.equal(wa[key], wb[key]), f"{name} {last} {key} differs"
        assert (b / "train.log").is_file() and not (a / "train.log").exists()  # a pooled run logs to its own file
    assert not torch.equal(_weights(tmp_path / "alone" / "run_s0" / last)["actor_state_dict.mlp.0.weight"],
                           _weights(tmp_path / "alone" / "run_s1" / last)["actor_state_dict.mlp.0.weight"])


def test_a_failing_run_names_itself_and_its_log_and_stops_its_siblings(make_cfg, tmp_path):
    cfg = make_cfg(f"run_dir={tmp_path}")
    jobs = [Job("slow", fail_or_sleep, cfg, tmp_path / "slow"), Job("bad", fail_or_sleep, cfg, tmp_path / "bad"),
            Job("never", fail_or_sleep, cfg, tmp_path / "never")]
    start = time.monotonic()
    with pytest.raises(RunFailedError, match=r"test run bad failed: ValueError: this run cannot train; log .*bad/"
                                             r"train\.log") as err:
        run_jobs(jobs, workers=2, threads=1, label="test")
    assert time.monotonic() - start < 100  # the sleeping sibling was stopped, not waited for
    assert "\n" not in str(err.value)
    assert "Traceback" in (tmp_path / "bad" / "train.log").read_text()
    assert not (tmp_path / "never").exists()  # the run not started is not started
