"""Compare BO surrogates (composite, fully Bayesian composite, SAAS, standard GP), uniform random search and grid
search on one replay cost.

For every seed each method gets the same cost (default objective configuration) on the same design box:

* ``composite``, ``composite_fb``, ``saas``, ``gp`` (and ``*_rest``, in the (K, q0) coordinates):
  :func:`legged_design.design.bo.run_bo` (seeded LHS of ``--num-initial`` points, then LogEI),
  ``--budget`` evaluations; run directories under ``<out>/<model>_seed<k>`` (a rerun resumes them).
* ``random``: ``--budget`` uniform designs.
* ``grid``: coordinate descent over the per-group 20 x 20 grids (the black-box form of the paper's grid
  search), points visited in a seed-shuffled order; it runs to convergence (>= 1200 evaluations). The exact
  product-grid optimum (separable form) is reported once.

A dense reference optimum (Sobol + Nelder-Mead polish, also started from the grid optimum) defines the regret.
Reported: evaluations until the best-so-far J is within 1 % of the reference (median over seeds; "not
reached" if more than half of the seeds never got there), best J and regret at the budget, seconds per BO
iteration (fit + acquisition) at n = 20, 50, 100 observed points. Writes ``compare.json`` and
``convergence.png`` into ``--out``.

Run: ``python benchmarks/compare_optimizers.py [--run runs/x | --rollout runs/x/rollouts/mass_3.npz] [--seeds 5]
[--budget 40]``
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from legged_design.config.design import BOConfig, ObjectiveConfig
from legged_design.config.saved import load_saved_config
from legged_design.design.baselines import (
    dense_reference_optimum,
    evaluations_to_reach,
    grid_cost_maps,
    grid_optimum,
    random_search,
    within_tolerance_target,
)
from legged_design.design.bo import run_bo, time_bo_iteration
from legged_design.design.objective import RolloutObjective
from legged_design.design.params import DesignBounds, DesignSpace, design_space_of
from legged_design.design.plots import plot_convergence
from legged_design.design.rollout_file import load_rollout, synthetic_rollout
from legged_design.paths import RunPaths
from legged_design.robots.description import robot_spec


def summarize(seqs: list[np.ndarray], target: float, reference: float, budget: int) -> dict:
    reach = [evaluations_to_reach(s, target) for s in seqs]
    hit = sorted(r for r in reach if r is not None)
    median = None
    if len(hit) * 2 >= len(seqs) and hit:
        # median over seeds, counting misses as +inf
        vals = sorted([r if r is not None else np.inf for r in reach])
        mid = vals[(len(vals) - 1) // 2]
        median = None if not np.isfinite(mid) else int(mid)
    best_at_budget = [float(np.min(s[:budget])) for s in seqs]
    checkpoints = {}
    for n in (10, 25, 50, 100, 400, 1000):
        if all(len(s) >= n for s in seqs):
            checkpoints[str(n)] = float(np.median([np.min(s[:n]) - reference for s in seqs]))
    return {
        "evals_to_1pct_per_seed": reach,
        "evals_to_1pct_median": median,
        "seeds_reaching_1pct": len(hit),
        "best_at_budget_median": float(np.median(best_at_budget)),
        "regret_at_budget_median": float(np.median(best_at_budget) - reference),
        "median_regret_at": checkpoints,
        "evaluations_per_seed": [len(s) for s in seqs],
    }


#: BO variants by name: (surrogate model, search space).
BO_METHODS = {
    "saas": ("saas", BOConfig.space), "gp": ("gp", BOConfig.space),
    "composite": ("composite", BOConfig.space), "composite_fb": ("composite_fb", BOConfig.space),
    "saas_rest": ("saas", "stiffness_rest"), "gp_rest": ("gp", "stiffness_rest"),
    "composite_rest": ("composite", "stiffness_rest"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", type=Path, default=None,
                    help="a run directory: its robot, objective, design box and the roll-out at the heaviest of its "
                         "design masses (design.masses of its saved configuration)")
    ap.add_argument("--rollout", type=Path, default=None, help="roll-out .npz (default: synthetic, or --run's)")
    ap.add_argument("--robot", default="bolt", help="the robot of the roll-out (bundled name or robot.yaml path)")
    ap.add_argument("--out", type=Path, default=Path("runs/compare_optimizers"))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--budget", type=int, default=40)
    ap.add_argument("--num-initial", type=int, default=10)
    ap.add_argument("--methods", nargs="+", default=["saas", "gp", "composite", "random", "grid"],
                    help="saas, gp, composite (in bo.space's default, (K, c = K q0)), saas_rest, gp_rest, "
                         "composite_rest (in (K, q0)), random, grid")
    ap.add_argument("--dense-points", type=int, default=16384)
    ap.add_argument("--timing-n", type=int, nargs="*", default=[20, 50, 100])
    ap.add_argument("--warmup", type=int, default=BOConfig.warmup_steps)
    ap.add_argument("--samples", type=int, default=BOConfig.num_samples)
    ap.add_argument("--thinning", type=int, default=BOConfig.thinning)
    ap.add_argument("--restarts", type=int, default=BOConfig.num_restarts)
    ap.add_argument("--raw-samples", type=int, default=BOConfig.raw_samples)
    ap.add_argument("--energy-model", default=None, help=f"default: --run's, else {ObjectiveConfig.energy_model}")
    ap.add_argument("--alpha", type=float, default=None, help=f"default: --run's, else {ObjectiveConfig.alpha}")
    args = ap.parse_args()
    torch.set_num_threads(1)  # small GP algebra; one thread is fastest on shared cores
    args.out.mkdir(parents=True, exist_ok=True)

    bounds = None
    if args.run is not None:
        cfg = load_saved_config(RunPaths(args.run).train / "config.yaml", quiet=True)  # as the run composed it
        design = design_space_of(cfg)
        bounds = DesignBounds.from_config(cfg.design.get("bounds") or {}, design)
        if args.energy_model is None:
            args.energy_model = str(cfg.design.objective.energy_model)
        if args.alpha is None:
            args.alpha = float(cfg.design.objective.alpha)
        if args.rollout is None:
            args.rollout = RunPaths(args.run).rollout(max(float(m) for m in cfg.design.masses))
    else:
        design = DesignSpace.of(robot_spec(args.robot))
    if args.rollout is None:
        ro = synthetic_rollout(design, 50, 10.0, 100.0, residual=0.3, spike_fraction=0.005, seed=0)
        source = "synthetic_rollout(50 robots, 10 s, 100 Hz, residual 0.3, spikes 0.5 %)"
    else:
        ro = load_rollout(args.rollout, design.joint_names)
        source = str(args.rollout)
    bounds = design.default_bounds() if bounds is None else bounds
    args.energy_model = ObjectiveConfig.energy_model if args.energy_model is None else args.energy_model
    args.alpha = ObjectiveConfig.alpha if args.alpha is None else args.alpha
    objective = RolloutObjective(ro, bounds, energy_model=args.energy_model, alpha=args.alpha)
    print(f"roll-out: {source}; objective {objective.describe()}")

    t0 = time.perf_counter()
    maps = grid_cost_maps(objective, bounds, 20)
    exact_grid = grid_optimum(objective, bounds, maps=maps)
    dense = dense_reference_optimum(objective, bounds, n_points=args.dense_points, polish_starts=4,
                                    extra_starts=[exact_grid.theta])
    ref = dense.cost
    target = within_tolerance_target(ref, 0.01)
    print(f"dense reference J = {ref:.6g} ({dense.n_evaluations} evaluations, {time.perf_counter() - t0:.1f} s); "
          f"exact product-grid optimum J = {exact_grid.cost:.6g}; 1 % target {target:.6g}")

    runs: dict[str, list[np.ndarray]] = {m: [] for m in args.methods}
    wall: dict[str, list[float]] = {m: [] for m in args.methods}
    for seed in range(args.seeds):
        for method in args.methods:
            t0 = time.perf_counter()
            if method in BO_METHODS:
                model, space = BO_METHODS[method]
                cfg = BOConfig(model=model, space=space, num_initial=args.num_initial, budget=args.budget, seed=seed,
                               warmup_steps=args.warmup, num_samples=args.samples, thinning=args.thinning,
                               num_restarts=args.restarts, raw_samples=args.raw_samples, progress=False,
                               tensorboard=False)
                res = run_bo(objective, bounds, cfg, args.out / f"{method}_seed{seed}")
                costs = res.costs
                # from the history, so that a run resumed from finished histories reports the original cost
                history_wall = sum(float(r.get(k) or 0.0) for r in res.history
                                   for k in ("eval_time_s", "fit_time_s", "acq_time_s"))
            elif method == "random":
                costs = random_search(objective, bounds, args.budget, seed=seed).costs
            elif method == "grid":
                costs = grid_optimum(lambda t: objective(t), bounds, maps=maps, method="coordinate-descent",
                                     order_seed=seed).costs
            else:
                raise SystemExit(f"unknown method {method!r}; valid: {', '.join(BO_METHODS)}, random, grid")
            wall[method].append(history_wall if method in BO_METHODS else time.perf_counter() - t0)
            runs[method].append(np.asarray(costs))
            print(f"seed {seed} {method:>6}: best J {np.min(costs[: args.budget]):.6g} at budget "
                  f"{args.budget}, reach 1 %: {evaluations_to_reach(costs, target)}, {wall[method][-1]:.1f} s")

    timing: dict[str, list[dict]] = {}
    for method in [m for m in args.methods if m in BO_METHODS]:
        model, space = BO_METHODS[method]
        cfg = BOConfig(model=model, space=space, warmup_steps=args.warmup, num_samples=args.samples,
                       thinning=args.thinning, num_restarts=args.restarts, raw_samples=args.raw_samples)
        time_bo_iteration(objective, bounds, cfg, 10)  # warm-up (JAX compilation, imports)
        timing[method] = [time_bo_iteration(objective, bounds, cfg, n) for n in args.timing_n]
        for t in timing[method]:
            print(f"{method}: one BO iteration at n = {t['n']}: fit {t['fit_s']:.2f} s + acquisition "
                  f"{t['acq_s']:.2f} s = {t['total_s']:.2f} s")

    summary = {m: summarize(runs[m], target, ref, args.budget) for m in args.methods}
    for m in args.methods:
        summary[m]["wall_s_per_seed_median"] = float(np.median(wall[m]))
    doc = {
        "rollout": source,
        "objective": objective.describe(),
        "bounds": bounds.to_dict(),
        "seeds": args.seeds,
        "budget": args.budget,
        "num_initial": args.num_initial,
        "nuts": {"warmup_steps": args.warmup, "num_samples": args.samples, "thinning": args.thinning},
        "acquisition": {"num_restarts": args.restarts, "raw_samples": args.raw_samples},
        "reference": {"cost": ref, "theta": design.theta_to_dict(dense.theta), "n_evaluations": dense.n_evaluations,
                      "sobol_best": dense.sobol_cost, "method": "Sobol + bounded Nelder-Mead"},
        "exact_product_grid": {"cost": exact_grid.cost, "theta": design.theta_to_dict(exact_grid.theta),
                               "n_evaluations": exact_grid.n_evaluations,
                               "combined_map_optima_cost": exact_grid.combined_map_cost},
        "target_1pct": target,
        "methods": summary,
        "bo_iteration_seconds": timing,
        "torch_threads": torch.get_num_threads(),
    }
    (args.out / "compare.json").write_text(json.dumps(doc, indent=2) + "\n")
    plot_convergence(runs, args.out / "convergence.png", reference=ref,
                     title=f"best J vs evaluations ({args.seeds} seeds, median and IQR)")
    print(f"\n{'method':>8} {'evals to 1 %':>14} {'seeds hit':>10} {'best J @budget':>15} {'regret':>10}")
    for m in args.methods:
        s = summary[m]
        e = s["evals_to_1pct_median"]
        print(f"{m:>8} {('not reached' if e is None else str(e)):>14} {s['seeds_reaching_1pct']:>5}/{args.seeds:<4} "
              f"{s['best_at_budget_median']:15.6g} {s['regret_at_budget_median']:10.3g}")
    print(f"wrote {args.out / 'compare.json'} and {args.out / 'convergence.png'}")


if __name__ == "__main__":
    main()
