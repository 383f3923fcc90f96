"""Shared fixtures: composing the real Hydra configuration with overrides."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from legged_design.config import CONF_DIR


def compose_config(overrides: list[str] | None = None) -> DictConfig:
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=["preset=tiny", *(overrides or [])])


@pytest.fixture
def make_cfg(tmp_path) -> Callable[..., DictConfig]:
    """Compose ``conf/config.yaml`` with the tiny preset, a temporary run directory and extra overrides."""

    def make(*overrides: str) -> DictConfig:
        return compose_config([f"run_dir={tmp_path / 'run'}", *overrides])

    return make
