"""Stage ``optimize``: Bayesian optimisation of the six PEA parameters on the recorded roll-outs.

One optimisation per added mass: ``design.added_mass`` when set, else every mass of ``design.masses`` (the
paper's Table I: 1, 2, 3 kg). Reads ``<run_dir>/rollouts/mass_<m>.npz``; writes ``<run_dir>/design/mass_<m>/``
(``history.jsonl`` appended per evaluation, ``theta.json``, cost maps, TensorBoard) and the Table I equivalent
``<run_dir>/design/table1.{csv,md}``. The top-level ``seed`` seeds the optimiser; seeds other than 0 write to
``design/mass_<m>_seed<s>/``, so ``-m design.added_mass=1,2,3 seed=0,1,2`` sweeps cleanly. A killed run
resumes from its history; a resume on a re-recorded roll-out or a changed objective is refused.

With ``design.closed_loop.enabled=true`` the cost is measured in closed loop instead: the policy the
roll-out at that mass was recorded with walks with each candidate spring (control type S), ``closed_loop.robots``
robots per candidate and ``closed_loop.candidates`` candidates per batched simulation, at the roll-out command and
torque limit. Outputs go to ``design/mass_<m>_closed_loop/``; the replay designs and Table I are left alone.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from legged_design.config.design import DesignConfig, validate_design_config
from legged_design.config.schema import recording_torque_limit
from legged_design.design.baselines import grid_cost_maps
from legged_design.design.bo import BOError, BOResult, run_bo
from legged_design.design.objective import RolloutObjective
from legged_design.design.params import GROUP_NAMES, PAPER_TABLE_I, DesignBounds, dict_to_theta
from legged_design.design.rollout_file import load_rollout
from legged_design.paths import RunPaths
from legged_design.rl import resolve_checkpoint
from legged_design.stages.common import set_torch_threads, stage_main


def run_optimize(cfg: DictConfig) -> dict[str, Any]:
    paths = RunPaths.of(cfg)
    set_torch_threads(int(cfg.train.torch_threads))
    design: DesignConfig = OmegaConf.to_object(cfg.design)
    design.bo.seed = int(cfg.seed)
    validate_design_config(design, prefix="design")
    masses = [float(design.added_mass)] if design.added_mass is not None else [float(m) for m in design.masses]
    results = {}
    if design.closed_loop.enabled:
        return {str(m): str(optimize_closed_loop(cfg, design, m)) for m in masses}
    for mass in masses:
        design.added_mass = mass
        out = paths.design_run(mass, int(cfg.seed))
        print(f"[optimize] +{mass:g} kg -> {out}")
        result = optimize_rollout(paths.rollout(mass), design, out)
        results[mass] = out / "theta.json"
        print(f"[optimize] +{mass:g} kg: best J = {result.cost:.4f} after {result.n_evaluations} evaluations")
    tables = {m: p for m, p in ((m, paths.theta(m, int(cfg.seed))) for m in [float(x) for x in design.masses])
              if p.is_file()}
    if tables:
        csv_path, md_path = build_table1(tables, paths.design, stem=paths.table1_stem(int(cfg.seed)))
        print(f"[optimize] Table I equivalent: {md_path}")
    return {str(m): str(p) for m, p in results.items()}


def optimize_closed_loop(cfg: DictConfig, design: DesignConfig, mass: float) -> Path:
    """BO of the closed-loop J at ``mass``; returns the ``theta.json`` path."""
    from legged_design.analysis.closed_loop import ClosedLoopObjective, load_train_config

    paths = RunPaths.of(cfg)
    cl = design.closed_loop
    if cl.policy == "conditioned":
        train_dir = paths.conditioned
        checkpoint = resolve_checkpoint("", train_dir, "train-conditioned")
    else:
        train_dir = paths.recorded_policy(mass)  # the policy the roll-outs at this mass were recorded with
        checkpoint = resolve_checkpoint("", train_dir, "train")
    objective = ClosedLoopObjective(load_train_config(train_dir), checkpoint, design.objective, mass,
                                    robots=cl.robots, candidates=cl.candidates, duration_s=cl.duration_s,
                                    settle_s=cl.settle_s, command=tuple(cfg.rollout.command),
                                    torque_limit=recording_torque_limit(cfg), fall_penalty=cl.fall_penalty)
    out = paths.design_run(mass, int(cfg.seed), closed_loop=True, policy=cl.policy)
    print(f"[optimize] closed loop, +{mass:g} kg -> {out}")
    bo = design.bo
    bo.model = cl.model  # a policy couples the joints: no composite surrogate here
    bo.eval_batch_size = max(int(bo.eval_batch_size), int(cl.candidates))  # fill the batched simulation
    info = {"objective": "closed_loop", "policy": str(checkpoint), "policy_kind": cl.policy,
            "robots_per_candidate": cl.robots,
            "duration_s": cl.duration_s, "settle_s": cl.settle_s, "command": list(cfg.rollout.command),
            "torque_limit": recording_torque_limit(cfg), "energy_model": design.objective.energy_model,
            "alpha": design.objective.alpha, "robust_quantile": design.objective.robust_quantile,
            "fall_penalty": cl.fall_penalty}
    fingerprint = {**{k: v for k, v in info.items() if k != "policy"},
                   "policy_sha256": hashlib.sha256(Path(checkpoint).read_bytes()).hexdigest()}
    result = run_bo(objective, DesignBounds.from_config(design.bounds), bo, out, added_mass=mass,
                    objective_info=info, objective_fingerprint=fingerprint)
    print(f"[optimize] closed loop +{mass:g} kg: best J = {result.cost:.4f} after {result.n_evaluations} "
          f"evaluations ({objective.n_evaluations} simulated in this call)")
    return out / "theta.json"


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
    validate_design_config(design_cfg, prefix="design")
    ro = load_rollout(rollout_path)
    if design_cfg.added_mass is not None and not math.isclose(float(design_cfg.added_mass), ro.added_mass,
                                                              abs_tol=1e-9):
        raise BOError(f"design.added_mass={design_cfg.added_mass:g} but {rollout_path} was recorded with "
                      f"{ro.added_mass:g} kg; set design.added_mass={ro.added_mass:g} or record a roll-out at "
                      f"{design_cfg.added_mass:g} kg (rollout.masses)")
    bounds = DesignBounds.from_config(design_cfg.bounds)
    objective = RolloutObjective(ro, bounds, design_cfg.objective)
    info = dict(objective.describe())
    info["rollout"] = str(rollout_path)
    if ro.meta:
        info["rollout_meta"] = ro.meta
    result = run_bo(objective, bounds, design_cfg.bo, out_dir, added_mass=ro.added_mass, objective_info=info)
    if cost_maps:
        from legged_design.design.plots import plot_cost_maps

        maps = grid_cost_maps(objective, bounds, design_cfg.grid_resolution)
        maps.save(Path(out_dir) / "cost_maps.npz")
        plot_cost_maps(maps, Path(out_dir) / "cost_maps.png", bo_theta=result.X, bo_best=result.theta,
                       title=f"added mass {ro.added_mass:g} kg")
    return result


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


@stage_main
def main(cfg: DictConfig) -> None:
    """BO of the PEA design per added mass: ``python -m legged_design.stages.optimize``."""
    run_optimize(cfg)


if __name__ == "__main__":
    main()
