"""Shared fixtures: composing the real Hydra configuration with overrides."""

from __future__ import annotations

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
