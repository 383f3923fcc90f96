r"""Bayesian optimisation of the PEA design (paper §II-B, §III-C) with persistence and resume.

Loop
----
1. Initial design: p points of a seeded ``scipy.stats.qmc.LatinHypercube`` in the unit cube, mapped to the
   physical box (:class:`~legged_design.design.params.DesignBounds`).
2. Until the budget N is spent: fit a GP surrogate to :math:`(u_i, y_i = -J(\theta_i))` (inputs
   :math:`u \in [0,1]^6` in the coordinates of ``bo.space``, see :mod:`legged_design.design.search_space`:
   the (K, q0) box or the (K, c = K q0) wedge; BoTorch maximises, so J is negated; optionally log-warped, see
   :func:`transform_costs`; outcomes standardised by ``Standardize``), then maximise Log Expected Improvement
   over the feasible unit coordinates with ``optimize_acqf`` and evaluate the proposal.

   * ``model="saas"``: ``SaasFullyBayesianSingleTaskGP`` (Matern-5/2, sparse axis-aligned subspace prior: global
     shrinkage :math:`\tau \sim HC(0.1)`, inverse squared length-scales :math:`\rho_d \sim HC(\tau)`), fitted
     by NUTS (``fit_fully_bayesian_model_nuts``, NumPyro/JAX with x64 on; seed distinct per run and
     iteration). The acquisition averages over the m retained MCMC hyperparameter sets, as the paper's
     :math:`EI(x) = \frac1m \sum_i EI_i(x)`; BoTorch averages LogEI with a log-mean-exp over the ensemble.
   * ``model="gp"``: ``SingleTaskGP`` with BoTorch's dimension-scaled priors fitted by MAP
     (``fit_gpytorch_mll``), the strong low-dimensional baseline.

   ``q = 1`` uses analytic ``LogExpectedImprovement``; ``q > 1`` uses ``qLogExpectedImprovement``.
   A deterministic replay cost gets a fixed noise variance ``noise_variance_rel * Var(y)``.

Persistence
-----------
Every evaluation is appended to ``<out_dir>/history.jsonl`` (flushed and fsynced) as soon as the objective
returns. A run started on an existing history reloads it (a partial last line from a kill is dropped),
regenerates the same seeded LHS and evaluates only the points still owed, refits and continues, so no
evaluation is lost or repeated. ``bo_config.json`` pins the settings that must not change across a resume
(model, seed, initial design, bounds); the budget may be raised. ``theta.json`` holds the best design so far.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.stats import qmc

from legged_design.config.design import BOConfig, DesignConfig, validate_bo_config, validate_design_config
from legged_design.design.composite import (
    check_composition,
    composite_acquisition,
    fit_composite_model,
    parts_matrix,
)
from legged_design.design.params import (
    GROUP_NAMES,
    PAPER_TABLE_I,
    PARAM_NAMES,
    DesignBounds,
    dict_to_theta,
    theta_physical_to_paper,
    theta_to_dict,
)
from legged_design.design.search_space import SearchSpace
from legged_design.errors import InputError
from legged_design.jsonio import to_builtin, write_json

HISTORY_FILE = "history.jsonl"
THETA_FILE = "theta.json"
CONFIG_FILE = "bo_config.json"
#: BOConfig fields that must agree between a run and its resume.
_PINNED = ("model", "num_initial", "seed", "lhs_optimization", "space")
#: Value of a pinned field in a history written before the field existed.
_PINNED_DEFAULTS = {"space": "stiffness_rest"}

Objective = Callable[[torch.Tensor], Any]


class BOError(InputError, RuntimeError):
    """The BO loop cannot proceed (inconsistent history, objective failure, ...)."""


@dataclass
class BOResult:
    """Outcome of :func:`run_bo` (all evaluations, in order, including resumed ones)."""

    theta: np.ndarray  # (6,) best physical design
    cost: float  # its J
    parts: dict[str, Any]  # its cost parts (robust_max, energy, ...)
    X: np.ndarray  # (n, 6) evaluated designs
    costs: np.ndarray  # (n,) their J
    model: str
    out_dir: Path
    best_index: int
    history: list[dict[str, Any]] = field(repr=False, default_factory=list)

    @property
    def n_evaluations(self) -> int:
        return int(self.costs.shape[0])

    @property
    def best_so_far(self) -> np.ndarray:
        return np.minimum.accumulate(self.costs)


# ---------------------------------------------------------------------------------------------- history I/O
def read_history(path: str | Path, repair: bool = True) -> list[dict[str, Any]]:
    """Records of a ``history.jsonl``; a truncated last line (killed mid-write) is dropped (and cut if repair).

    A corrupt line elsewhere raises :class:`BOError`.
    """
    path = Path(path)
    if not path.exists():
        return []
    raw = path.read_bytes()
    lines = raw.split(b"\n")
    records: list[dict[str, Any]] = []
    offset = 0  # byte offset of the current line
    for i, line in enumerate(lines):
        if line.strip():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                if all(not rest.strip() for rest in lines[i + 1 :]):
                    if repair:  # cut the partial record so that the next append starts a clean line
                        with open(path, "r+b") as f:
                            f.truncate(offset)
                    return records
                raise BOError(f"{path}: line {i + 1} is not valid JSON; fix or remove it before resuming") from None
        offset += len(line) + 1
    if repair and raw and not raw.endswith(b"\n"):
        with open(path, "ab") as f:  # last record complete but its newline lost
            f.write(b"\n")
    return records


def append_history(path: str | Path, record: Mapping[str, Any]) -> None:
    """Append one JSON record and force it to disk."""
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(dict(record), default=to_builtin) + "\n")
        f.flush()
        os.fsync(f.fileno())


def _write_json(path: Path, obj: Mapping[str, Any]) -> None:
    write_json(path, dict(obj))


# ---------------------------------------------------------------------------------------------- design pieces
def lhs_design(p: int, seed: int, d: int = 6, optimization: str | None = None) -> np.ndarray:
    """Seeded Latin hypercube of p points in ``[0, 1]^d`` (identical for identical arguments)."""
    return qmc.LatinHypercube(d=d, optimization=optimization, rng=np.random.default_rng(seed)).random(p)


def _enable_jax_x64() -> None:
    # BoTorch copies the training data into JAX when the SAAS model is built; JAX must be in x64 by then,
    # otherwise NUTS silently runs in float32 (slower mixing, saturated trees).
    import jax

    jax.config.update("jax_enable_x64", True)


def iteration_seed(seed: int, n_observed: int) -> int:
    """Seed of the NUTS chain and acquisition optimiser when ``n_observed`` points are known.

    Depends only on (run seed, data size), so a resumed run refits exactly as the uninterrupted one would.
    """
    return int((seed * 1_000_003 + n_observed * 7919 + 17) % (2**31 - 1))


def transform_costs(costs: np.ndarray, log_transform: bool) -> np.ndarray:
    r"""Outcomes the surrogate models (maximised): :math:`y = -J`, or with ``log_transform``

    .. math:: y = -\log(J - J_{min} + s), \qquad s = 0.1\,(\mathrm{median}(J) - J_{min}) + 10^{-12},

    a monotone warp (so the minimiser is unchanged) that compresses the decades a replay cost spans over the
    box while staying nearly linear within ~s of the best value; the shift makes it valid for J <= 0.
    """
    c = np.asarray(costs, dtype=np.float64)
    if not log_transform:
        return -c
    lo = float(c.min())
    s = 0.1 * (float(np.median(c)) - lo) + 1e-12
    return -np.log(c - lo + s)


_SAAS_FITS = 0  # SAAS fits in this process, for the periodic JAX cache clearing


def fit_surrogate(X: torch.Tensor, Y: torch.Tensor, cfg: BOConfig, seed: int) -> Any:
    """Fit the configured surrogate on unit-cube inputs ``X (n, 6)`` and outcomes ``Y (n, 1)`` (maximised).

    Every NUTS fit traces a fresh model closure, and JAX keeps the compiled executables: measured here, about
    230 MB of resident memory and 1000 memory maps per fit, so a long run dies after ~60 fits at the kernel's
    65530 maps ("LLVM ERROR: Unable to allocate section memory"). ``jax.clear_caches()`` after every
    ``cfg.jax_clear_every``-th fit bounds this; a fit right after a clear pays ~5 s of recompilation.
    """
    global _SAAS_FITS
    from botorch.models.transforms.outcome import Standardize

    Yvar = None
    if cfg.noise_variance_rel is not None:
        var = float(Y.var()) if Y.shape[0] > 1 else 1.0
        Yvar = torch.full_like(Y, float(cfg.noise_variance_rel) * max(var, 1e-12))
    if cfg.model == "saas":
        _enable_jax_x64()
        from botorch.fit import fit_fully_bayesian_model_nuts
        from botorch.models.fully_bayesian import SaasFullyBayesianSingleTaskGP

        model = SaasFullyBayesianSingleTaskGP(
            train_X=X, train_Y=Y, train_Yvar=Yvar, outcome_transform=Standardize(m=1)
        )
        fit_fully_bayesian_model_nuts(
            model,
            max_tree_depth=int(cfg.max_tree_depth),
            warmup_steps=int(cfg.warmup_steps),
            num_samples=int(cfg.num_samples),
            thinning=int(cfg.thinning),
            disable_progbar=True,
            seed=seed,
        )
        _SAAS_FITS += 1
        every = int(getattr(cfg, "jax_clear_every", 0))
        if every > 0 and _SAAS_FITS % every == 0:
            import jax

            jax.clear_caches()
        return model
    if cfg.model == "gp":
        from botorch.fit import fit_gpytorch_mll
        from botorch.models import SingleTaskGP
        from gpytorch.mlls import ExactMarginalLogLikelihood

        torch.manual_seed(seed)
        model = SingleTaskGP(X, Y, train_Yvar=Yvar, outcome_transform=Standardize(m=1))
        fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
        return model
    raise BOError(f"unknown BO model {cfg.model!r}; valid: saas, gp")


def propose(model: Any, best_y: float, cfg: BOConfig, q: int, seed: int,
            space: SearchSpace | None = None, acquisition: Any = None) -> torch.Tensor:
    """Maximise (q)LogEI over the unit cube (and the constraints of ``space``); returns ``(q, 6)`` candidates.

    ``acquisition`` replaces the (q)LogEI of ``model`` (the composite surrogate brings its own).
    """
    from botorch.acquisition.analytic import LogExpectedImprovement
    from botorch.acquisition.logei import qLogExpectedImprovement
    from botorch.optim import optimize_acqf
    from botorch.sampling import SobolQMCNormalSampler

    d = len(PARAM_NAMES)
    unit = torch.stack([torch.zeros(d), torch.ones(d)]).to(torch.float64)
    if acquisition is not None:
        acq = acquisition
    elif q == 1:
        acq = LogExpectedImprovement(model, best_f=best_y)
    else:
        acq = qLogExpectedImprovement(
            model, best_f=best_y, sampler=SobolQMCNormalSampler(torch.Size([128]), seed=seed)
        )
    torch.manual_seed(seed)
    constraints = None if space is None else space.inequality_constraints()
    cand, _ = optimize_acqf(
        acq, bounds=unit, q=q, num_restarts=int(cfg.num_restarts), raw_samples=int(cfg.raw_samples),
        options={"seed": seed}, inequality_constraints=constraints,
    )
    return cand.detach().clamp(0.0, 1.0)


def suggest(
    X: torch.Tensor, costs: np.ndarray, cfg: BOConfig, q: int, seed: int, space: SearchSpace,
    parts: np.ndarray | None = None, alpha: float = 0.0,
) -> tuple[np.ndarray, Any, float, float]:
    """One BO step: fit the surrogate to unit coordinates ``X (n, 6)`` and costs, maximise the acquisition.

    ``parts (n, 6)`` and ``alpha`` feed the composite surrogate. Returns ``(q, 6)`` candidates, the model, and
    the fit and acquisition seconds.
    """
    t0 = time.perf_counter()
    Y = torch.as_tensor(transform_costs(costs, cfg.log_transform)).unsqueeze(-1)
    acquisition = None
    if cfg.model == "composite":
        if parts is None:
            raise BOError("bo.model=composite needs the part values of every evaluation")
        check_composition(parts, costs, alpha)
        model = fit_composite_model(X, torch.as_tensor(parts), cfg.noise_variance_rel, seed)
        acquisition = composite_acquisition(model, float(np.min(costs)), alpha, seed)
    else:
        model = fit_surrogate(X, Y, cfg, seed)
    fit_t = time.perf_counter() - t0
    t0 = time.perf_counter()
    cand = propose(model, float(Y.max()), cfg, q, seed, space, acquisition).numpy()
    return cand, model, fit_t, time.perf_counter() - t0


def model_lengthscales(model: Any) -> np.ndarray | None:
    """Length-scales of the surrogate in unit-cube units (median over MCMC samples for SAAS)."""
    if hasattr(model, "median_lengthscale"):
        return model.median_lengthscale.detach().cpu().numpy().reshape(-1)
    mod = getattr(model, "covar_module", None)
    while mod is not None and not hasattr(mod, "lengthscale") and hasattr(mod, "base_kernel"):
        mod = mod.base_kernel
    ls = getattr(mod, "lengthscale", None)
    return None if ls is None else ls.detach().cpu().numpy().reshape(-1)


def evaluate_objective(objective: Objective, theta: torch.Tensor) -> tuple[np.ndarray, list[dict[str, float]]]:
    """Call a batch objective; returns costs ``(b,)`` and per-design extra parts.

    The objective may return a tensor/array of costs, or a mapping with key ``"cost"`` and other ``(b,)`` parts;
    an object with a ``parts`` method (like :class:`~legged_design.design.objective.RolloutObjective`) is asked
    for its parts.
    """
    out = objective.parts(theta) if hasattr(objective, "parts") else objective(theta)
    extra: dict[str, np.ndarray] = {}
    if isinstance(out, Mapping):
        if "cost" not in out:
            raise BOError("objective returned a mapping without key 'cost'")
        cost = out["cost"]
        extra = {k: _np(v).reshape(-1) for k, v in out.items() if k != "cost"}
    else:
        cost = out
    c = _np(cost).reshape(-1).astype(np.float64)
    b = theta.shape[0]
    if c.shape[0] != b:
        raise BOError(f"objective returned {c.shape[0]} costs for {b} designs")
    if not np.all(np.isfinite(c)):
        i = int(np.flatnonzero(~np.isfinite(c))[0])
        raise BOError(f"objective returned a non-finite cost {c[i]} for theta {theta[i].tolist()}")
    parts = [{k: float(v[i]) for k, v in extra.items() if v.shape[0] == b} for i in range(b)]
    return c, parts


def _np(x: Any) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)


# ---------------------------------------------------------------------------------------------- main loop
def _make_record(
    index: int, phase: str, iteration: int, theta: np.ndarray, unit: np.ndarray, cost: float,
    parts: Mapping[str, float], wall: float, fit_time: float | None, acq_time: float | None, model: str,
) -> dict[str, Any]:
    return {
        "index": index,
        "phase": phase,
        "iteration": iteration,
        "model": model,
        "theta": theta.tolist(),
        "theta_paper": theta_physical_to_paper(theta).tolist(),
        "theta_unit": unit.tolist(),
        "design": theta_to_dict(theta),
        "cost": float(cost),
        "parts": dict(parts),
        "eval_time_s": wall,
        "fit_time_s": fit_time,
        "acq_time_s": acq_time,
        "timestamp": time.time(),
    }


def _check_config(out_dir: Path, cfg: BOConfig, bounds: DesignBounds, param_names: Sequence[str],
                  has_history: bool) -> None:
    path = out_dir / CONFIG_FILE
    pinned = {k: getattr(cfg, k) for k in _PINNED}
    current = {"pinned": pinned, "bounds": bounds.to_dict(), "param_names": list(param_names)}
    if path.exists() and has_history:
        old = json.loads(path.read_text())
        for key in ("param_names",):
            if old.get(key) != current[key]:
                raise BOError(f"{out_dir}: history was made with {key}={old.get(key)}; use a new out_dir")
        for k, v in pinned.items():
            was = old.get("pinned", {}).get(k, _PINNED_DEFAULTS.get(k))
            if was != v:
                raise BOError(
                    f"{out_dir}: history was made with bo.{k}={was!r}, now {v!r}; use the same setting to resume "
                    "or a new out_dir"
                )
        ob = old.get("bounds", {})
        if not (np.allclose(ob.get("lower", []), bounds.lower) and np.allclose(ob.get("upper", []), bounds.upper)):
            raise BOError(f"{out_dir}: history was made with other design bounds; use a new out_dir")
    full = dict(current)
    full["bo"] = asdict(cfg) if hasattr(cfg, "__dataclass_fields__") else dict(cfg)
    _write_json(path, full)


def _coerce_bo_config(cfg: Any) -> BOConfig:
    if isinstance(cfg, BOConfig):
        return cfg
    fields = BOConfig.__dataclass_fields__
    src = cfg if isinstance(cfg, Mapping) else {k: getattr(cfg, k) for k in fields if hasattr(cfg, k)}
    return BOConfig(**{k: src[k] for k in fields if k in src})


def run_bo(
    objective: Objective,
    bounds: DesignBounds,
    bo_cfg: BOConfig,
    out_dir: str | Path,
    added_mass: float | None = None,
    param_names: Sequence[str] = PARAM_NAMES,
    objective_info: Mapping[str, Any] | None = None,
) -> BOResult:
    """Minimise a batch objective over the design box with BO; persist and resume in ``out_dir``.

    Args:
        objective: callable on a ``(b, 6)`` float64 tensor of physical designs returning ``(b,)`` costs (or a
            mapping with ``"cost"`` and further parts); a closed-loop simulation cost fits the same slot.
        bounds: the physical design box.
        bo_cfg: :class:`~legged_design.config.design.BOConfig`.
        out_dir: directory of ``history.jsonl``, ``theta.json``, ``bo_config.json`` and ``tensorboard/``.
        added_mass: recorded in ``theta.json``.
        param_names: names of the 6 parameters (TensorBoard tags, config pinning).
        objective_info: extra description stored in ``theta.json`` (energy model, roll-out path, ...).

    Returns:
        :class:`BOResult` over all evaluations in the history.
    """
    cfg = _coerce_bo_config(bo_cfg)
    validate_bo_config(cfg)
    if len(param_names) != len(PARAM_NAMES):
        raise BOError(f"param_names must have {len(PARAM_NAMES)} entries, got {len(param_names)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    hist_path = out / HISTORY_FILE
    history = read_history(hist_path)
    if history and not cfg.resume:
        raise BOError(f"{hist_path} already holds {len(history)} evaluations; set bo.resume=true or use a new "
                      "out_dir")
    for i, rec in enumerate(history):
        if rec.get("index") != i:
            raise BOError(f"{hist_path}: record {i} has index {rec.get('index')}; the history is not contiguous")
    _check_config(out, cfg, bounds, param_names, has_history=bool(history))
    space = SearchSpace(cfg.space, bounds)
    alpha = _composite_alpha(objective) if cfg.model == "composite" else 0.0
    threads_before = torch.get_num_threads()
    if cfg.torch_threads > 0:
        torch.set_num_threads(int(cfg.torch_threads))

    writer = None
    if cfg.tensorboard:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(log_dir=str(out / "tensorboard"))

    from tqdm.auto import tqdm

    X_unit = [np.asarray(r["theta_unit"], dtype=np.float64) for r in history]
    costs = [float(r["cost"]) for r in history]
    bar = tqdm(total=cfg.budget, initial=min(len(history), cfg.budget), desc=f"BO[{cfg.model}]",
               disable=not cfg.progress, dynamic_ncols=True)
    if costs:
        bar.set_postfix(best=f"{min(costs):.5g}")

    def record(batch_unit: np.ndarray, phase: str, iterations: Sequence[int], fit_t: float | None,
               acq_t: float | None) -> None:
        theta = space.to_theta(batch_unit)
        theta_t = torch.as_tensor(theta, dtype=torch.float64)
        t0 = time.perf_counter()
        c, parts = evaluate_objective(objective, theta_t)
        wall = (time.perf_counter() - t0) / len(c)
        for i in range(len(c)):
            idx = len(costs)
            rec = _make_record(idx, phase, int(iterations[i]), theta[i], batch_unit[i], c[i], parts[i], wall,
                               fit_t, acq_t, cfg.model)
            append_history(hist_path, rec)
            history.append(rec)
            X_unit.append(batch_unit[i])
            costs.append(float(c[i]))
            if writer is not None:
                writer.add_scalar("BO/cost", c[i], idx + 1)
                writer.add_scalar("BO/best_cost", min(costs), idx + 1)
            bar.update(1)
            bar.set_postfix(best=f"{min(costs):.5g}")
        _write_theta(out, history, cfg.model, added_mass, objective_info)

    try:
        # initial design: regenerate the seeded LHS and evaluate only the points still owed
        lhs = space.initial_design(lhs_design(cfg.num_initial, cfg.seed, len(PARAM_NAMES), cfg.lhs_optimization))
        done_init = [r for r in history if r["phase"] == "init"]
        for r in done_init:
            i = int(r["iteration"])
            if i >= len(lhs) or not np.allclose(r["theta_unit"], lhs[i], atol=1e-9):
                raise BOError(f"{hist_path}: initial point {i} differs from the seeded LHS; settings changed")
        n_init = min(cfg.num_initial, cfg.budget)
        todo = list(range(len(done_init), n_init))
        if todo and len(history) != len(done_init):
            raise BOError(f"{hist_path}: BO points precede a complete initial design; the history is inconsistent")
        for s in range(0, len(todo), cfg.eval_batch_size):
            idx = todo[s : s + cfg.eval_batch_size]
            record(lhs[idx], "init", idx, None, None)

        iteration = 1 + max((int(r["iteration"]) for r in history if r["phase"] == "bo"), default=-1)
        while len(costs) < cfg.budget:
            n = len(costs)
            seed = iteration_seed(cfg.seed, n)
            X = torch.as_tensor(np.stack(X_unit), dtype=torch.float64)
            q = min(cfg.q, cfg.budget - n)
            parts = parts_matrix(history) if cfg.model == "composite" else None
            cand, model, fit_t, acq_t = suggest(X, np.asarray(costs), cfg, q, seed, space, parts, alpha)
            if writer is not None:
                writer.add_scalar("BO/fit_time_s", fit_t, n)
                writer.add_scalar("BO/acq_time_s", acq_t, n)
                ls = model_lengthscales(model)
                if ls is not None and ls.shape[0] == len(param_names):
                    for name, v in zip(param_names, ls, strict=True):
                        writer.add_scalar(f"BO/lengthscale/{name}", float(v), n)
            record(cand, "bo", [iteration] * q, fit_t, acq_t)
            iteration += 1
    finally:
        bar.close()
        if writer is not None:
            writer.close()
        torch.set_num_threads(threads_before)
    return _result(out, history, cfg.model)


def _composite_alpha(objective: Objective) -> float:
    """alpha of an objective whose J composes from per-group parts, else a one-line error."""
    if not getattr(objective, "separable_groups", False) or not hasattr(objective, "alpha"):
        raise BOError("bo.model=composite needs the replay objective with the per-joint robust max "
                      "(design.objective.robust_mode=per_joint); use bo.model=saas or gp for this objective")
    return float(objective.alpha)


def _best(history: Sequence[Mapping[str, Any]]) -> int:
    return int(np.argmin([r["cost"] for r in history]))


def _write_theta(out: Path, history: Sequence[Mapping[str, Any]], model: str, added_mass: float | None,
                 info: Mapping[str, Any] | None) -> None:
    b = history[_best(history)]
    theta = np.asarray(b["theta"])
    doc: dict[str, Any] = theta_to_dict(theta)
    doc.update({
        "cost": b["cost"],
        "parts": b.get("parts", {}),
        "evaluations": len(history),
        "best_index": b["index"],
        "added_mass": added_mass,
        "model": model,
        "theta": theta.tolist(),
        "theta_paper": theta_physical_to_paper(theta).tolist(),
        "param_names": list(PARAM_NAMES),
        "convention": "physical: tau_spring = -K (q - q0), K >= 0; paper k = -K; hip_roll rest_angle is the "
                      "left leg's (right = -rest_angle)",
    })
    if info:
        doc["objective"] = dict(info)
    _write_json(out / THETA_FILE, doc)


def _result(out: Path, history: list[dict[str, Any]], model: str) -> BOResult:
    if not history:
        raise BOError(f"{out}: no evaluation was made")
    i = _best(history)
    return BOResult(
        theta=np.asarray(history[i]["theta"]), cost=float(history[i]["cost"]),
        parts=dict(history[i].get("parts", {})), X=np.asarray([r["theta"] for r in history]),
        costs=np.asarray([r["cost"] for r in history]), model=model, out_dir=out, best_index=i, history=history,
    )


def load_result(out_dir: str | Path) -> BOResult:
    """Rebuild a :class:`BOResult` from a finished (or interrupted) run directory."""
    out = Path(out_dir)
    history = read_history(out / HISTORY_FILE, repair=False)
    model = history[0].get("model", "?") if history else "?"
    return _result(out, history, model)


def time_bo_iteration(objective: Objective, bounds: DesignBounds, bo_cfg: BOConfig, n: int,
                      seed: int = 0) -> dict[str, float]:
    """Seconds of one BO iteration (fit + acquisition) with n observed LHS points (no persistence)."""
    cfg = _coerce_bo_config(bo_cfg)
    space = SearchSpace(cfg.space, bounds)
    u = space.initial_design(lhs_design(n, seed + 12345, len(PARAM_NAMES)))
    c, part_rows = evaluate_objective(objective, torch.as_tensor(space.to_theta(u)))
    parts, alpha = None, 0.0
    if cfg.model == "composite":
        alpha = _composite_alpha(objective)
        parts = parts_matrix([{"index": i, "parts": p} for i, p in enumerate(part_rows)])
    _, _, fit_t, acq_t = suggest(torch.as_tensor(u), c, cfg, 1, iteration_seed(seed, n), space, parts, alpha)
    return {"n": n, "fit_s": fit_t, "acq_s": acq_t, "total_s": fit_t + acq_t}


# ---------------------------------------------------------------------------------------------- roll-out entry
def optimize_rollout(
    rollout_path: str | Path,
    design_cfg: DesignConfig,
    out_dir: str | Path,
    cost_maps: bool = True,
) -> BOResult:
    """Load a roll-out file, build the batched replay objective and run BO into ``out_dir``.

    With ``cost_maps`` the per-group 20 x 20 grid (``design_cfg.grid_resolution``) is also evaluated and
    saved as ``cost_maps.npz`` and ``cost_maps.png`` (BO evaluations green, grid optimum red).
    """
    from legged_design.design.objective import RolloutObjective
    from legged_design.design.rollout_file import load_rollout

    validate_design_config(design_cfg)
    ro = load_rollout(rollout_path)
    if design_cfg.added_mass is not None and not math.isclose(float(design_cfg.added_mass), ro.added_mass,
                                                              abs_tol=1e-9):
        raise BOError(f"added_mass = {design_cfg.added_mass} but {Path(rollout_path).name} was recorded with "
                      f"{ro.added_mass}; pick the matching roll-out")
    bounds = DesignBounds.from_config(design_cfg.bounds)
    objective = RolloutObjective(ro, bounds, design_cfg.objective)
    info = dict(objective.describe())
    info["rollout"] = str(rollout_path)
    if ro.meta:
        info["rollout_meta"] = ro.meta
    result = run_bo(objective, bounds, design_cfg.bo, out_dir, added_mass=ro.added_mass, objective_info=info)
    if cost_maps:
        from legged_design.design.baselines import grid_cost_maps
        from legged_design.design.plots import plot_cost_maps

        maps = grid_cost_maps(objective, bounds, design_cfg.grid_resolution)
        maps.save(Path(out_dir) / "cost_maps.npz")
        plot_cost_maps(maps, Path(out_dir) / "cost_maps.png", bo_theta=result.X, bo_best=result.theta,
                       title=f"added mass {ro.added_mass:g} kg")
    return result


# ---------------------------------------------------------------------------------------------- Table I
def build_table1(
    entries: Mapping[float, str | Path | Mapping[str, Any]],
    out_dir: str | Path,
    stem: str = "table1",
) -> tuple[Path, Path]:
    """Table I equivalent over several added masses: ``<stem>.csv`` and ``<stem>.md`` in ``out_dir``.

    Args:
        entries: added mass [kg] -> ``theta.json`` path (or its loaded dict).

    Each row gives our K, q0 and k_paper per group next to the paper's k* and q0* (blank where Table I has
    no such mass), plus the cost and number of evaluations.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for mass in sorted(entries):
        e = entries[mass]
        doc = json.loads(Path(e).read_text()) if isinstance(e, str | Path) else dict(e)
        theta = dict_to_theta(doc)
        paper = PAPER_TABLE_I.get(float(mass))
        row: dict[str, Any] = {"added_mass": float(mass)}
        for g, name in enumerate(GROUP_NAMES):
            row[f"{name}_K"] = theta[g]
            row[f"{name}_q0"] = theta[3 + g]
            row[f"{name}_k_paper"] = -theta[g]
            row[f"{name}_paper_k"] = paper[name][0] if paper else None
            row[f"{name}_paper_q0"] = paper[name][1] if paper else None
        row["cost"] = doc.get("cost")
        row["evaluations"] = doc.get("evaluations")
        row["model"] = doc.get("model")
        rows.append(row)
    csv_path = out / f"{stem}.csv"
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["added_mass"])
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})

    def fmt(v: Any) -> str:
        return "–" if v is None else f"{v:.4f}"

    head = ["Extra mass [kg]"]
    for name in GROUP_NAMES:
        pretty = name.replace("_", " ")
        head += [f"{pretty} K", f"{pretty} k_paper (paper k*)", f"{pretty} q0 (paper q0*)"]
    head += ["J", "evals"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [f"{r['added_mass']:g}"]
        for name in GROUP_NAMES:
            cells += [
                fmt(r[f"{name}_K"]),
                f"{fmt(r[f'{name}_k_paper'])} ({fmt(r[f'{name}_paper_k'])})",
                f"{fmt(r[f'{name}_q0'])} ({fmt(r[f'{name}_paper_q0'])})",
            ]
        cells += ["–" if r["cost"] is None else f"{r['cost']:.4g}", str(r["evaluations"] or "–")]
        lines.append("| " + " | ".join(cells) + " |")
    md = ("Optimal PEA parameters (physical K = -k_paper >= 0 in N m/rad, q0 in rad; hip roll q0 is the left "
          "leg's). Paper values of Table I in parentheses.\n\n" + "\n".join(lines) + "\n")
    md_path = out / f"{stem}.md"
    md_path.write_text(md)
    return csv_path, md_path
