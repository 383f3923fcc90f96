"""Bayesian optimisation of the PEA design: :mod:`.history` (persistence, resume checks), :mod:`.surrogates`
(the name -> (fit, acquisition) table) and :mod:`.loop` (the loop itself). BoTorch and JAX are imported lazily,
when a surrogate is fitted."""

from legged_design.design.bo.history import (
    CONFIG_FILE,
    HISTORY_FILE,
    THETA_FILE,
    BOError,
    BOResult,
    load_result,
    read_history,
)
from legged_design.design.bo.loop import lhs_design, run_bo, time_bo_iteration
from legged_design.design.bo.surrogates import SURROGATES, transform_costs

__all__ = [
    "CONFIG_FILE",
    "HISTORY_FILE",
    "SURROGATES",
    "THETA_FILE",
    "BOError",
    "BOResult",
    "lhs_design",
    "load_result",
    "read_history",
    "run_bo",
    "time_bo_iteration",
    "transform_costs",
]
