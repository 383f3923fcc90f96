"""Shared fixtures: composing the real Hydra configuration with overrides."""

from __future__ import annotations

import sys
from collections.abc import Callable

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from legged_design.config import CONF_DIR


def compose_config(overrides: list[str] | None = None) -> DictConfig:
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=["preset=tiny", *(overrides or [])])


@pytest.fixture(scope="module")
def one_thread():
    """Torch on one thread for a module (the design tests time nothing, but two threads on two busy cores
    make small GP fits 30x slower)."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture
def make_cfg(tmp_path) -> Callable[..., DictConfig]:
    """Compose ``conf/config.yaml`` with the tiny preset, a temporary run directory and extra overrides."""

    def make(*overrides: str) -> DictConfig:
        return compose_config([f"run_dir={tmp_path / 'run'}", *overrides])

    return make


def stage_error_line(main: Callable[[], object], monkeypatch, capsys, *argv: str) -> str:
    """Run a stage's entry point in this process with ``argv``; assert it exits 2 with one ``error:`` line, no
    traceback, and return that line."""
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.setattr(sys, "argv", ["stage", "hydra.output_subdir=null", *argv])
    with pytest.raises(SystemExit) as exit_info:
        main()
    err = capsys.readouterr().err
    assert exit_info.value.code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    return lines[0]


@pytest.fixture(scope="module")
def robot():
    """Bolt's robot description (``resources/robots/bolt/``)."""
    from legged_design.robots.description import load_robot

    return load_robot("bolt")


@pytest.fixture(scope="module")
def sm(robot):
    """A quasi-static model of Bolt with the schema's statics settings, no random starts."""
    from legged_design.analysis.statics import StaticsModel
    from legged_design.config.schema import StaticsConfig

    return StaticsModel(robot, StaticsConfig(random_starts=0))
