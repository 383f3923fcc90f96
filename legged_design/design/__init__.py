"""PEA design optimisation on recorded roll-outs: parameters, cost, BO loop, baselines, figures.

Submodules: :mod:`.params` (theta <-> joints, bounds, conventions, design files, Table I), :mod:`.rollout_file`
(roll-out format), :mod:`.objective` (batched J), :mod:`.search_space` (surrogate coordinates),
:mod:`.composite` (per-part surrogate maths), :mod:`.bo` (history, surrogates, loop), :mod:`.baselines` (grid,
random, dense reference) and :mod:`.plots`. Importing this package does not import BoTorch or JAX; the
surrogates do so lazily.
"""

from legged_design.design.params import (
    GROUP_NAMES,
    JOINT_NAMES,
    PAPER_TABLE_I,
    PARAM_NAMES,
    DesignBounds,
    DesignParamError,
    dict_to_theta,
    paper_table_theta,
    theta_to_dict,
    theta_to_joint,
)
from legged_design.design.rollout_file import (
    Rollout,
    RolloutFormatError,
    load_rollout,
    save_rollout,
)

__all__ = [
    "GROUP_NAMES",
    "JOINT_NAMES",
    "PAPER_TABLE_I",
    "PARAM_NAMES",
    "DesignBounds",
    "DesignParamError",
    "Rollout",
    "RolloutFormatError",
    "dict_to_theta",
    "load_rollout",
    "paper_table_theta",
    "save_rollout",
    "theta_to_dict",
    "theta_to_joint",
]
