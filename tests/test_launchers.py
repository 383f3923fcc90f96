"""The scale-out launcher configurations compose (local joblib and SLURM submitit)."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir

from legged_design.config import CONF_DIR


@pytest.mark.parametrize(("launcher", "target"), [
    ("parallel", "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"),
    ("slurm", "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"),
])
def test_launcher_configs_compose(launcher, target):
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[f"hydra/launcher={launcher}", "seed=1"], return_hydra_config=True)
    assert cfg.hydra.launcher._target_ == target
    assert cfg.seed == 1
