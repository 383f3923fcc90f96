"""Configuration schemas of the design (PEA optimisation) stage.

Plain dataclasses without any Hydra import: the stage layer registers them in Hydra's ConfigStore and hands
the resulting objects (or OmegaConf views of them, which behave alike) to :mod:`legged_design.design`.

All quantities are in SI units and in the *physical* spring convention

    tau_spring = -K (q - q0),  K >= 0  [N m / rad],

of the project (the paper writes ``tau = k (q - q0)`` with ``k = -K``). :func:`validate_design_config` checks a
configuration against the checks declared beside each field and raises :class:`DesignConfigError` with a
one-line message naming the offending field.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from legged_design.config.checks import (
    Relation,
    check_values,
    choice,
    count,
    integer,
    mass_list,
    nonneg,
    number,
    positive,
    relation,
)
from legged_design.errors import ConfigError

#: Names of the energy models understood by :mod:`legged_design.design.objective`.
ENERGY_MODELS: tuple[str, ...] = ("mechanical", "positive", "absolute", "joule")
#: How the robust maximum torque is pooled over the joints.
ROBUST_MODES: tuple[str, ...] = ("per_joint", "pooled")
#: Surrogate models of the BO loop (:data:`legged_design.design.bo.surrogates.SURROGATES`).
BO_MODELS: tuple[str, ...] = ("composite", "composite_fb", "saas", "gp")
#: Coordinates the BO surrogate works in (:mod:`legged_design.design.search_space`).
SEARCH_SPACES: tuple[str, ...] = ("stiffness_preload", "stiffness_rest")
CLOSED_LOOP_POLICIES: tuple[str, ...] = ("recorded", "conditioned")
#: Torch dtypes the batched objective can run in.
OBJECTIVE_DTYPES: tuple[str, ...] = ("float32", "float64")


class DesignConfigError(ConfigError):
    """A design configuration value is invalid (the message names the field and the fix)."""


@dataclass
class GroupBoundsConfig:
    """Box bounds of one joint group's spring parameters (physical convention)."""

    K_min: float = nonneg(0.0)  # lowest stiffness [N m/rad]; >= 0 (a passive spring cannot push away from q0)
    K_max: float = positive(2.0)  # highest stiffness [N m/rad]; 2.0 contains every |k*| of Table I (<= 1.86)
    q0_min: float = number(-math.pi / 2)  # lowest rest angle [rad] of the group's q0 (its first member's angle)
    q0_max: float = number(math.pi / 2)  # highest rest angle [rad]; +-pi/2 contains all Table I rest angles

    RELATIONS: ClassVar[tuple[Relation, ...]] = (
        relation("K_min K_max", lambda a, b: a < b, "K_min < K_max"),
        relation("q0_min q0_max", lambda a, b: a < b, "q0_min < q0_max"),
    )


@dataclass
class ObjectiveConfig:
    """Cost J(theta) = robust_max |tau_m| + alpha * E(tau_m, q) on a recorded roll-out (paper Eq. 6)."""

    alpha: float = nonneg(0.1)  # weight of the energy term [N m / W]: E is an average power per robot in W
    energy_model: str = choice("joule", ENERGY_MODELS)  # "joule" = copper loss, the paper's stated assumption
    robust_quantile: float = number(0.99, lo=0.0, hi=1.0, lo_open=True)  # quantile of |tau_m| used as the robust
    #                                 maximum (drops <= 1 % spikes)
    robust_mode: str = choice("per_joint", ROBUST_MODES)  # "per_joint": quantile per joint, then max over
    #                                 joints; "pooled": one quantile over all joints' samples
    joule_factor: float = positive(1.0)  # multiplies R i^2; 1.5 gives 3-phase copper loss for amplitude-invariant i_q
    dtype: str = choice("float32", OBJECTIVE_DTYPES)  # torch dtype of the heavy batched parts; linear sufficient
    #                                 statistics are float64
    chunk_size: int = count(256)  # designs evaluated together, bounds the temporary memory (~ chunk * samples)
    device: str = "cpu"  # torch device of the batched evaluation
    k_intervals: int = count(64)  # stiffness sub-intervals used to prune the quantile candidates (exact for any value)


@dataclass
class BOConfig:
    """Bayesian optimisation loop: surrogate, search space, initial design, acquisition and NUTS settings."""

    model: str = choice("composite", BO_MODELS)  # "composite" (a MAP GP per joint group and part of J, J composed
    #                           from them), "composite_fb" (the same with fully Bayesian part GPs fitted by NUTS),
    #                           "saas" (the paper's SaasFullyBayesianSingleTaskGP + NUTS on J) or "gp"
    #                           (SingleTaskGP + MAP fit on J); see design/bo/surrogates.py
    space: str = choice("stiffness_preload", SEARCH_SPACES)  # surrogate coordinates: "stiffness_preload" (K, c =
    #                           K q0), where J is nearly convex, or "stiffness_rest" (K, q0), the paper's
    num_initial: int = count(10)  # p, size of the seeded Latin hypercube initial design
    budget: int = count(20)  # N, total number of evaluations including the initial design
    q: int = count(1)  # candidates per BO iteration (q = 1: analytic LogEI, q > 1: qLogEI)
    seed: int = integer(0, lo=0)  # seeds the LHS, the acquisition optimiser and (with the iteration) NUTS
    warmup_steps: int = count(256)  # NUTS warm-up steps (BoTorch recommends >= 256)
    num_samples: int = count(128)  # NUTS samples kept before thinning (BoTorch recommends >= 128)
    thinning: int = count(16)  # keep every n-th NUTS sample: num_samples / thinning GP hyperparameter sets
    max_tree_depth: int = count(6)  # NUTS maximum tree depth
    jax_clear_every: int = count(8, lo=0)  # call jax.clear_caches() after every n-th NUTS fit (0: never); each
    #                           fit leaves compiled code and memory maps behind (design/bo/surrogates.py: nuts_fit)
    num_restarts: int = count(10)  # L-BFGS-B restarts of the acquisition optimiser
    raw_samples: int = count(512)  # Sobol points scored to pick the restarts
    noise_variance_rel: float | None = number(1e-5, lo=0.0, lo_open=True, nullable=True)  # fixed noise variance
    #                           relative to Var(y); None: infer noise
    log_transform: bool = True  # model y = -log(J - min J + s) (J spans decades over the box; surrogates.py)
    lhs_optimization: str | None = choice(None, (None, "random-cd", "lloyd"))  # scipy LatinHypercube optimization
    eval_batch_size: int = count(1)  # initial-design points per objective call (each persisted after its call)
    progress: bool = True  # tqdm progress bar with the best J so far
    tensorboard: bool = True  # write BO/* scalars to <out_dir>/tensorboard
    resume: bool = True  # continue from <out_dir>/history.jsonl; False refuses a non-empty history
    torch_threads: int = count(1, lo=0)  # torch threads inside the loop (restored after): small GP algebra runs
    #                        fastest on one thread, and more threads contend with the simulator; 0 leaves it as is

    RELATIONS: ClassVar[tuple[Relation, ...]] = (
        relation("num_initial budget", lambda p, n: n >= p,
                 "budget >= num_initial"),
        relation("thinning num_samples", lambda t, n: t <= n, "thinning <= num_samples (else no MCMC sample kept)"),
    )


@dataclass
class ClosedLoopConfig:
    """J measured in simulation with the candidate springs on the trained policy (analysis/closed_loop.py)."""

    enabled: bool = False  # optimise the closed-loop J instead of the replay J; writes design/mass_<m>_closed_loop/
    robots: int = count(16)  # robots per candidate design
    candidates: int = count(4)  # candidate designs simulated together in one batch
    duration_s: float = positive(5.0)  # measured window per candidate [s]
    settle_s: float = nonneg(1.0)  # settling time before measuring [s]
    fall_penalty: float = nonneg(20.0)  # added to J per unit fall rate (J covers only samples before a fall)
    policy: str = choice("recorded", CLOSED_LOOP_POLICIES)  # who walks with the candidates: "recorded" (the policy
    #                           the roll-out at that mass was recorded with, unchanged) or "conditioned" (the
    #                           design-conditioned policy of conditioned/, which sees each candidate in its input)
    model: str = choice("saas", ("saas", "gp"))  # surrogate of the closed-loop BO (replaces bo.model): the composite
    #                      surrogates need the replay objective's separable parts, which a policy couples


@dataclass
class DesignConfig:
    """Everything the design stage needs for one added base mass."""

    added_mass: float | None = nonneg(None, nullable=True)  # kg added to the base; must match the roll-out's
    #                                                         added_mass if set
    bounds: dict[str, GroupBoundsConfig] = field(default_factory=dict)  # design box (physical) per spring group
    #                             of the robot (robot.yaml: spring_groups), by group name; a group not named gets
    #                             the default GroupBoundsConfig box, a name that is no group of the robot is an
    #                             error; set it in conf/robot/<name>.yaml or with ++design.bounds={knee:{K_max:3.0}}
    objective: ObjectiveConfig = field(default_factory=ObjectiveConfig)  # cost on the roll-out
    bo: BOConfig = field(default_factory=BOConfig)  # optimiser settings
    grid_resolution: int = count(20, lo=2)  # points per axis of the per-group (K, q0) cost maps (paper: 20 x 20)
    masses: list[float] = mass_list(["${retrain.design_mass}"])  # type: ignore[list-item]  # masses of the Table I
    #                                  equivalent (default: the design mass; the robot's conf lists its own)
    closed_loop: ClosedLoopConfig = field(default_factory=ClosedLoopConfig)  # the expensive objective option


def validate_design_config(cfg: Any, prefix: str = "design", group_names: Sequence[str] | None = None) -> None:
    """Validate a whole :class:`DesignConfig` (a dataclass, DictConfig or mapping) against its declared checks;
    raises :class:`DesignConfigError` with a one-line message naming the field. With ``group_names`` (the robot's
    spring groups) every key of ``bounds`` must name one of them."""
    _checked(cfg, DesignConfig, prefix)
    if group_names is not None:
        bounds = cfg["bounds"] if isinstance(cfg, Mapping) else getattr(cfg, "bounds", None)
        check_bounds_keys(bounds, group_names, f"{prefix}.bounds")


def validate_bounds_config(bounds: Any, prefix: str = "bounds", group_names: Sequence[str] | None = None) -> None:
    """Check ``design.bounds`` (``{group: GroupBoundsConfig}``): K_min >= 0 and every lower bound below its upper
    bound; with ``group_names`` (the robot's spring groups) also that every key names one of them."""
    for key in (bounds or {}):
        _checked(bounds[key], GroupBoundsConfig, f"{prefix}.{key}")
    if group_names is not None:
        check_bounds_keys(bounds, group_names, prefix)


def check_bounds_keys(bounds: Any, group_names: Sequence[str], prefix: str = "design.bounds") -> None:
    """Raise :class:`DesignConfigError` for a key of ``bounds`` that names none of ``group_names``."""
    for key in (bounds or {}):
        if str(key) not in group_names:
            raise DesignConfigError(f"{prefix}.{key}: the robot has no spring group {str(key)!r}; its groups: "
                                    f"{', '.join(group_names)}")


def validate_objective_config(obj: Any, prefix: str = "objective") -> None:
    """Check an :class:`ObjectiveConfig` (known energy model and mode, quantile in (0, 1], ...)."""
    _checked(obj, ObjectiveConfig, prefix)


def validate_bo_config(bo: Any, prefix: str = "bo") -> None:
    """Check a :class:`BOConfig` (known model, budget >= initial design, positive NUTS settings, ...)."""
    _checked(bo, BOConfig, prefix)


def _checked(cfg: Any, schema: type, prefix: str) -> None:
    try:
        check_values(cfg, schema, f"{prefix}.")
    except ConfigError as err:
        raise DesignConfigError(str(err)) from None
