"""What every stage shares: the Hydra entry decorator, seeding, threads, run directories, JSON output."""

from __future__ import annotations

import os
import random
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from legged_design.config import CONF_DIR
from legged_design.errors import InputError
from legged_design.jsonio import write_json  # noqa: F401 - re-exported for the stages


def stage_main(func: Callable[[DictConfig], Any]) -> Callable[[], Any]:
    """Wrap ``func(cfg)`` as a Hydra entry point on ``conf/config.yaml``.

    Known input errors (missing files, bad values) print one line naming the problem, not a traceback.
    """

    @hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
    def _main(cfg: DictConfig) -> Any:
        try:
            return func(cfg)
        except InputError as err:
            if os.environ.get("LEGGED_DESIGN_DEBUG"):
                raise
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    _main.__doc__ = func.__doc__
    return _main


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002 - seeds the legacy global RNG that third-party code may use
    torch.manual_seed(seed)


def set_torch_threads(n: int) -> None:
    if n > 0:
        torch.set_num_threads(n)


def save_config(cfg: DictConfig, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(cfg, path, resolve=True)
