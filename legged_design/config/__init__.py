"""Configuration schemas and their registration in Hydra's ConfigStore."""

from __future__ import annotations

from hydra.core.config_store import ConfigStore

from legged_design.config.schema import Config, check_known_keys
from legged_design.resources import CONF_DIR

__all__ = ["CONF_DIR", "check_known_keys", "register_configs"]


def register_configs() -> None:
    """Register the root schema as ``base_config`` (the first entry of ``conf/config.yaml``'s defaults)."""
    ConfigStore.instance().store(name="base_config", node=Config)


register_configs()
