"""Configuration schemas and their registration in Hydra's ConfigStore."""

from __future__ import annotations

from pathlib import Path

from hydra.core.config_store import ConfigStore

from legged_design.config.schema import Config

#: The ``conf/`` directory of the project.
CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


def register_configs() -> None:
    """Register the root schema as ``base_config`` (the first entry of ``conf/config.yaml``'s defaults)."""
    ConfigStore.instance().store(name="base_config", node=Config)


register_configs()
