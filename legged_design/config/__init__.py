"""Configuration schemas and their registration in Hydra's ConfigStore."""

from __future__ import annotations

from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from legged_design.config.schema import Config, check_known_keys
from legged_design.resources import CONF_DIR

__all__ = ["CONF_DIR", "check_known_keys", "register_configs"]


def register_configs() -> None:
    """Register the root schema as ``base_config`` (the first entry of ``conf/config.yaml``'s defaults), and the
    ``mass_tag`` resolver (:func:`_mass_tag_resolver`)."""
    ConfigStore.instance().store(name="base_config", node=Config)
    if not OmegaConf.has_resolver("mass_tag"):
        OmegaConf.register_new_resolver("mass_tag", _mass_tag_resolver)


def _mass_tag_resolver(mass: Any, *, _root_: Any) -> str:
    """``${mass_tag:retrain.design_mass}`` (a key) or ``${mass_tag:3}`` (a value): the directory name of a mass,
    ``mass_3`` for 3.0 kg (:func:`legged_design.paths.mass_tag`), so that sweep overrides name design files and
    run directories the way the stages do. It takes a key because Hydra's override grammar refuses nested
    interpolations (``${mass_tag:${retrain.design_mass}}``) on the command line."""
    from legged_design.paths import mass_tag

    if isinstance(mass, str):
        try:
            mass = float(mass)
        except ValueError:
            mass = OmegaConf.select(_root_, mass, throw_on_missing=True)
    return mass_tag(mass)


register_configs()
