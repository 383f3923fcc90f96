"""Configuration schemas of the design (PEA optimisation) stage.

Plain dataclasses without any Hydra import: the stage layer registers them in Hydra's ConfigStore and hands
the resulting objects (or OmegaConf views of them, which behave alike) to :mod:`legged_design.design`.

All quantities are in SI units and in the *physical* spring convention

    tau_spring = -K (q - q0),  K >= 0  [N m / rad],

of the project (the paper writes ``tau = k (q - q0)`` with ``k = -K``). :func:`validate_design_config` checks a
configuration and raises :class:`DesignConfigError` with a one-line message naming the offending field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from legged_design.errors import InputError
from legged_design.robots.description import DEFAULT_ROBOT, robot_spec

#: Names of the energy models understood by :mod:`legged_design.design.objective`.
ENERGY_MODELS: tuple[str, ...] = ("mechanical", "positive", "absolute", "joule")
#: How the robust maximum torque is pooled over the 6 joints.
ROBUST_MODES: tuple[str, ...] = ("per_joint", "pooled")
#: Surrogate models of the BO loop (:data:`legged_design.design.bo.surrogates.SURROGATES`).
BO_MODELS: tuple[str, ...] = ("composite", "composite_fb", "saas", "gp")
#: Coordinates the BO surrogate works in (:mod:`legged_design.design.search_space`).
SEARCH_SPACES: tuple[str, ...] = ("stiffness_preload", "stiffness_rest")
CLOSED_LOOP_POLICIES: tuple[str, ...] = ("recorded", "conditioned")
#: Joint groups sharing one (K, q0) pair (paper Eq. 8-10), from the design robot's ``robot.yaml``.
GROUP_NAMES: tuple[str, ...] = robot_spec(DEFAULT_ROBOT).spring_group_names
#: Torch dtypes the batched objective can run in.
OBJECTIVE_DTYPES: tuple[str, ...] = ("float32", "float64")


class DesignConfigError(InputError, ValueError):
    """A design configuration value is invalid (the message names the field and the fix)."""


@dataclass
class GroupBoundsConfig:
    """Box bounds of one joint group's spring parameters (physical convention)."""

    K_min: float = 0.0  # lowest stiffness [N m/rad]; >= 0 (a passive spring cannot push away from q0)
    K_max: float = 2.0  # highest stiffness [N m/rad]; 2.0 contains every |k*| of the paper's Table I (<= 1.86)
    q0_min: float = -math.pi / 2  # lowest rest angle [rad]; the left leg's angle for the hip roll group
    q0_max: float = math.pi / 2  # highest rest angle [rad]; +-pi/2 contains all Table I rest angles


@dataclass
class SpringBoundsConfig:
    """Design box of the 6 free parameters theta = (K_hr, K_hp, K_kn, q0_hr, q0_hp, q0_kn)."""

    hip_roll: GroupBoundsConfig = field(default_factory=GroupBoundsConfig)  # HAA pair, q0 mirrored L/R
    hip_pitch: GroupBoundsConfig = field(default_factory=GroupBoundsConfig)  # HFE pair, q0 equal L/R
    knee: GroupBoundsConfig = field(default_factory=GroupBoundsConfig)  # KFE pair, q0 equal L/R


@dataclass
class ObjectiveConfig:
    """Cost J(theta) = robust_max |tau_m| + alpha * E(tau_m, q) on a recorded roll-out (paper Eq. 6)."""

    alpha: float = 0.1  # weight of the energy term [N m / W]: E is an average power per robot in W
    energy_model: str = "joule"  # one of ENERGY_MODELS; "joule" = copper loss, the paper's stated assumption
    robust_quantile: float = 0.99  # quantile of |tau_m| used as the robust maximum (drops <= 1 % spikes)
    robust_mode: str = "per_joint"  # "per_joint": quantile per joint, then max over joints; "pooled": one
    #                                 quantile over all 6 joints' samples
    joule_factor: float = 1.0  # multiplies R i^2; 1.5 gives 3-phase copper loss for amplitude-invariant i_q
    dtype: str = "float32"  # torch dtype of the heavy batched parts; linear sufficient statistics are float64
    chunk_size: int = 256  # designs evaluated together, bounds the temporary memory (~ chunk * samples)
    device: str = "cpu"  # torch device of the batched evaluation
    k_intervals: int = 64  # stiffness sub-intervals used to prune the quantile candidates (exact for any value)


@dataclass
class BOConfig:
    """Bayesian optimisation loop: surrogate, search space, initial design, acquisition and NUTS settings."""

    model: str = "composite"  # "composite" (a MAP GP per joint group and part of J, J composed from them),
    #                           "composite_fb" (the same with fully Bayesian part GPs fitted by NUTS),
    #                           "saas" (the paper's SaasFullyBayesianSingleTaskGP + NUTS on J) or "gp"
    #                           (SingleTaskGP + MAP fit on J); see design/bo/surrogates.py
    space: str = "stiffness_preload"  # surrogate coordinates: "stiffness_preload" (K, c = K q0), where J is
    #                                   nearly convex, or "stiffness_rest" (K, q0), the paper's; search_space.py
    num_initial: int = 12  # p, size of the seeded Latin hypercube initial design (2 d for d = 6)
    budget: int = 60  # N, total number of evaluations including the initial design
    q: int = 1  # candidates per BO iteration (q = 1: analytic LogEI, q > 1: qLogEI)
    seed: int = 0  # seeds the LHS, the acquisition optimiser and (combined with the iteration) NUTS
    warmup_steps: int = 256  # NUTS warm-up steps (BoTorch recommends >= 256)
    num_samples: int = 128  # NUTS samples kept before thinning (BoTorch recommends >= 128)
    thinning: int = 16  # keep every n-th NUTS sample: num_samples / thinning GP hyperparameter sets
    max_tree_depth: int = 6  # NUTS maximum tree depth
    jax_clear_every: int = 8  # call jax.clear_caches() after every n-th NUTS fit (0: never); each fit leaves
    #                           compiled code and memory maps behind (design/bo/surrogates.py: nuts_fit)
    num_restarts: int = 10  # L-BFGS-B restarts of the acquisition optimiser
    raw_samples: int = 512  # Sobol points scored to pick the restarts
    noise_variance_rel: float | None = 1e-5  # fixed noise variance relative to Var(y); None: infer noise
    log_transform: bool = True  # model y = -log(J - min J + s) (J spans decades over the box; surrogates.py)
    lhs_optimization: str | None = None  # scipy LatinHypercube optimization ("random-cd", "lloyd" or None)
    eval_batch_size: int = 1  # initial-design points per objective call (each persisted after its call)
    progress: bool = True  # tqdm progress bar with the best J so far
    tensorboard: bool = True  # write BO/* scalars to <out_dir>/tensorboard
    resume: bool = True  # continue from <out_dir>/history.jsonl; False refuses a non-empty history
    torch_threads: int = 1  # torch threads inside the loop (restored after): small GP algebra runs fastest on
    #                        one thread, and more threads contend with the simulator; 0 leaves it as is


@dataclass
class ClosedLoopConfig:
    """J measured in simulation with the candidate springs on the trained policy (analysis/closed_loop.py)."""

    enabled: bool = False  # optimise the closed-loop J instead of the replay J; writes design/mass_<m>_closed_loop/
    robots: int = 16  # robots per candidate design
    candidates: int = 4  # candidate designs simulated together in one batch
    duration_s: float = 5.0  # measured window per candidate [s]
    settle_s: float = 1.0  # settling time before measuring [s]
    fall_penalty: float = 20.0  # added to J per unit fall rate (J covers only samples before a fall)
    policy: str = "recorded"  # who walks with the candidates: "recorded" (the policy the roll-out at that mass was
    #                           recorded with, unchanged) or "conditioned" (the design-conditioned policy of
    #                           conditioned/, which sees each candidate in its input); stages/train_conditioned.py
    model: str = "saas"  # surrogate of the closed-loop BO (replaces bo.model): "saas" or "gp"; the composite
    #                      surrogates need the replay objective's separable parts, which a policy couples


@dataclass
class DesignConfig:
    """Everything the design stage needs for one added base mass."""

    added_mass: float | None = None  # kg added to the base; must match the roll-out's added_mass if set
    bounds: SpringBoundsConfig = field(default_factory=SpringBoundsConfig)  # design box (physical)
    objective: ObjectiveConfig = field(default_factory=ObjectiveConfig)  # cost on the roll-out
    bo: BOConfig = field(default_factory=BOConfig)  # optimiser settings
    grid_resolution: int = 20  # points per axis of the per-group (K, q0) cost maps (paper: 20 x 20)
    dense_points: int = 65536  # Sobol points of the dense reference optimum (regret baseline)
    dense_polish_starts: int = 4  # best Sobol points polished with bounded Nelder-Mead
    random_budget: int = 400  # evaluations of the uniform random-search baseline
    masses: list[float] = field(default_factory=lambda: [1.0, 2.0, 3.0])  # masses of the Table I equivalent
    closed_loop: ClosedLoopConfig = field(default_factory=ClosedLoopConfig)  # the expensive objective option


def _get(cfg: Any, name: str) -> Any:
    # Works for dataclasses, OmegaConf DictConfig and plain dicts alike.
    if isinstance(cfg, dict):
        return cfg[name]
    return getattr(cfg, name)


def _finite(value: Any, where: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DesignConfigError(f"{where} = {value!r} is not a number") from None
    if not math.isfinite(v):
        raise DesignConfigError(f"{where} = {value!r} must be finite")
    return v


def validate_bounds_config(bounds: Any, prefix: str = "bounds") -> None:
    """Check a :class:`SpringBoundsConfig`: K_min >= 0 and every lower bound below its upper bound."""
    for group in GROUP_NAMES:
        g = _get(bounds, group)
        k_lo = _finite(_get(g, "K_min"), f"{prefix}.{group}.K_min")
        k_hi = _finite(_get(g, "K_max"), f"{prefix}.{group}.K_max")
        q_lo = _finite(_get(g, "q0_min"), f"{prefix}.{group}.q0_min")
        q_hi = _finite(_get(g, "q0_max"), f"{prefix}.{group}.q0_max")
        if k_lo < 0.0:
            raise DesignConfigError(
                f"{prefix}.{group}.K_min = {k_lo} is negative; physical stiffness K >= 0 "
                "(the paper's negative k is -K)"
            )
        if k_lo >= k_hi:
            raise DesignConfigError(
                f"{prefix}.{group}.K_min = {k_lo} must be < {prefix}.{group}.K_max = {k_hi}"
            )
        if q_lo >= q_hi:
            raise DesignConfigError(
                f"{prefix}.{group}.q0_min = {q_lo} must be < {prefix}.{group}.q0_max = {q_hi}"
            )


def validate_objective_config(obj: Any, prefix: str = "objective") -> None:
    """Check an :class:`ObjectiveConfig` (known energy model and mode, quantile in (0, 1], ...)."""
    model = _get(obj, "energy_model")
    if model not in ENERGY_MODELS:
        raise DesignConfigError(
            f"{prefix}.energy_model = {model!r} is unknown; valid: {', '.join(ENERGY_MODELS)}"
        )
    mode = _get(obj, "robust_mode")
    if mode not in ROBUST_MODES:
        raise DesignConfigError(f"{prefix}.robust_mode = {mode!r} is unknown; valid: {', '.join(ROBUST_MODES)}")
    qt = _finite(_get(obj, "robust_quantile"), f"{prefix}.robust_quantile")
    if not 0.0 < qt <= 1.0:
        raise DesignConfigError(f"{prefix}.robust_quantile = {qt} must lie in (0, 1]")
    if _finite(_get(obj, "alpha"), f"{prefix}.alpha") < 0.0:
        raise DesignConfigError(f"{prefix}.alpha must be >= 0")
    if _finite(_get(obj, "joule_factor"), f"{prefix}.joule_factor") <= 0.0:
        raise DesignConfigError(f"{prefix}.joule_factor must be > 0")
    dtype = _get(obj, "dtype")
    if dtype not in OBJECTIVE_DTYPES:
        raise DesignConfigError(f"{prefix}.dtype = {dtype!r} is unknown; valid: {', '.join(OBJECTIVE_DTYPES)}")
    if int(_get(obj, "chunk_size")) < 1:
        raise DesignConfigError(f"{prefix}.chunk_size must be >= 1")
    if int(_get(obj, "k_intervals")) < 1:
        raise DesignConfigError(f"{prefix}.k_intervals must be >= 1")


def validate_bo_config(bo: Any, prefix: str = "bo") -> None:
    """Check a :class:`BOConfig` (known model, budget >= initial design, positive NUTS settings, ...)."""
    model = _get(bo, "model")
    if model not in BO_MODELS:
        raise DesignConfigError(f"{prefix}.model = {model!r} is unknown; valid: {', '.join(BO_MODELS)}")
    p = int(_get(bo, "num_initial"))
    n = int(_get(bo, "budget"))
    if p < 1:
        raise DesignConfigError(f"{prefix}.num_initial = {p} must be >= 1")
    if n < p:
        raise DesignConfigError(
            f"{prefix}.budget = {n} is smaller than {prefix}.num_initial = {p}; raise the budget or shrink the "
            "initial design"
        )
    if int(_get(bo, "jax_clear_every")) < 0:
        raise DesignConfigError(f"{prefix}.jax_clear_every must be >= 0 (0 never clears)")
    for name in ("q", "warmup_steps", "num_samples", "thinning", "max_tree_depth", "num_restarts",
                 "raw_samples", "eval_batch_size"):
        if int(_get(bo, name)) < 1:
            raise DesignConfigError(f"{prefix}.{name} must be >= 1")
    if int(_get(bo, "thinning")) > int(_get(bo, "num_samples")):
        raise DesignConfigError(f"{prefix}.thinning must be <= {prefix}.num_samples (no MCMC sample kept)")
    if int(_get(bo, "torch_threads")) < 0:
        raise DesignConfigError(f"{prefix}.torch_threads must be >= 0")
    nv = _get(bo, "noise_variance_rel")
    if nv is not None and _finite(nv, f"{prefix}.noise_variance_rel") <= 0.0:
        raise DesignConfigError(f"{prefix}.noise_variance_rel must be > 0 or None (inferred noise)")
    space = _get(bo, "space")
    if space not in SEARCH_SPACES:
        raise DesignConfigError(f"{prefix}.space = {space!r} is unknown; valid: {', '.join(SEARCH_SPACES)}")
    lo = _get(bo, "lhs_optimization")
    if lo not in (None, "random-cd", "lloyd"):
        raise DesignConfigError(f"{prefix}.lhs_optimization = {lo!r}; valid: None, 'random-cd', 'lloyd'")


def validate_design_config(cfg: Any, prefix: str = "design") -> None:
    """Validate a whole :class:`DesignConfig`; raises :class:`DesignConfigError` with a one-line message."""
    am = _get(cfg, "added_mass")
    if am is not None and _finite(am, f"{prefix}.added_mass") < 0.0:
        raise DesignConfigError(f"{prefix}.added_mass = {am} must be >= 0 kg")
    validate_bounds_config(_get(cfg, "bounds"), f"{prefix}.bounds")
    validate_objective_config(_get(cfg, "objective"), f"{prefix}.objective")
    validate_bo_config(_get(cfg, "bo"), f"{prefix}.bo")
    if int(_get(cfg, "grid_resolution")) < 2:
        raise DesignConfigError(f"{prefix}.grid_resolution must be >= 2")
    if int(_get(cfg, "dense_points")) < 1:
        raise DesignConfigError(f"{prefix}.dense_points must be >= 1")
    if int(_get(cfg, "dense_polish_starts")) < 0:
        raise DesignConfigError(f"{prefix}.dense_polish_starts must be >= 0")
    if int(_get(cfg, "random_budget")) < 1:
        raise DesignConfigError(f"{prefix}.random_budget must be >= 1")
    cl = _get(cfg, "closed_loop")
    for name in ("robots", "candidates"):
        if int(_get(cl, name)) < 1:
            raise DesignConfigError(f"{prefix}.closed_loop.{name} = {_get(cl, name)} must be >= 1")
    if _get(cl, "model") not in ("saas", "gp"):
        raise DesignConfigError(f"{prefix}.closed_loop.model = {_get(cl, 'model')!r}; valid: saas, gp (the "
                                "composite surrogates need the replay objective's separable parts)")
    if _get(cl, "policy") not in CLOSED_LOOP_POLICIES:
        raise DesignConfigError(f"{prefix}.closed_loop.policy = {_get(cl, 'policy')!r}; valid: "
                                f"{', '.join(CLOSED_LOOP_POLICIES)}")
    if _finite(_get(cl, "duration_s"), f"{prefix}.closed_loop.duration_s") <= 0.0:
        raise DesignConfigError(f"{prefix}.closed_loop.duration_s must be > 0 s")
