"""Stage ``optimize``: Bayesian optimisation of the six PEA parameters on the recorded roll-outs.

One optimisation per added mass: ``design.added_mass`` when set, else every mass of ``design.masses`` (the
paper's Table I: 1, 2, 3 kg). Reads ``<run_dir>/rollouts/mass_<m>.npz``; writes ``<run_dir>/design/mass_<m>/``
(``history.jsonl`` appended per evaluation, ``theta.json``, cost maps, TensorBoard) and the Table I equivalent
``<run_dir>/design/table1.{csv,md}``. The top-level ``seed`` seeds the optimiser; seeds other than 0 write to
``design/mass_<m>_seed<s>/``, so ``-m design.added_mass=1,2,3 seed=0,1,2`` sweeps cleanly. A killed run
resumes from its history.

With ``design.closed_loop.enabled=true`` the cost is measured in closed loop instead: the policy the
roll-out at that mass was recorded with walks with each candidate spring (control type S), ``closed_loop.robots``
robots per candidate and ``closed_loop.candidates`` candidates per batched simulation, at the roll-out command and
torque limit. Outputs go to ``design/mass_<m>_closed_loop/``; the replay designs and Table I are left alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from legged_design.config.design import DesignConfig, validate_design_config
from legged_design.config.schema import recording_torque_limit
from legged_design.design.bo import build_table1, optimize_rollout
from legged_design.design.rollout_file import rollout_path
from legged_design.rl import resolve_checkpoint
from legged_design.stages.common import run_dir, set_torch_threads, stage_main
from legged_design.stages.retrain import design_dir


def design_out_dir(root: Path, mass: float, seed: int) -> Path:
    base = design_dir(root, mass)
    return base if seed == 0 else base.with_name(f"{base.name}_seed{seed}")


def run_optimize(cfg: DictConfig) -> dict[str, Any]:
    root = run_dir(cfg)
    set_torch_threads(int(cfg.train.torch_threads))
    design: DesignConfig = OmegaConf.to_object(cfg.design)
    design.bo.seed = int(cfg.seed)
    masses = [float(design.added_mass)] if design.added_mass is not None else [float(m) for m in design.masses]
    results = {}
    if design.closed_loop.enabled:
        return {str(m): str(optimize_closed_loop(cfg, design, m)) for m in masses}
    for mass in masses:
        design.added_mass = mass
        out = design_out_dir(root, mass, int(cfg.seed))
        print(f"[optimize] +{mass:g} kg -> {out}")
        result = optimize_rollout(rollout_path(root, mass), design, out)
        results[mass] = out / "theta.json"
        print(f"[optimize] +{mass:g} kg: best J = {result.cost:.4f} after {result.n_evaluations} evaluations")
    tables = {m: p for m, p in ((m, design_out_dir(root, m, int(cfg.seed)) / "theta.json") for m in
                                [float(x) for x in design.masses]) if p.is_file()}
    if tables:
        csv_path, md_path = build_table1(tables, root / "design",
                                         stem="table1" if int(cfg.seed) == 0 else f"table1_seed{cfg.seed}")
        print(f"[optimize] Table I equivalent: {md_path}")
    return {str(m): str(p) for m, p in results.items()}


def optimize_closed_loop(cfg: DictConfig, design: DesignConfig, mass: float) -> Path:
    """BO of the closed-loop J at ``mass``; returns the ``theta.json`` path."""
    from legged_design.analysis.closed_loop import ClosedLoopObjective, load_train_config
    from legged_design.design.bo import run_bo
    from legged_design.design.params import DesignBounds
    from legged_design.stages.rollout import recorded_policy_dir

    validate_design_config(design)
    root = run_dir(cfg)
    train_dir = recorded_policy_dir(root, mass)  # the policy the roll-outs at this mass were recorded with
    checkpoint = resolve_checkpoint("", train_dir, "train")
    cl = design.closed_loop
    objective = ClosedLoopObjective(load_train_config(train_dir), checkpoint, design.objective, mass,
                                    robots=cl.robots, candidates=cl.candidates, duration_s=cl.duration_s,
                                    settle_s=cl.settle_s, command=tuple(cfg.rollout.command),
                                    torque_limit=recording_torque_limit(cfg), fall_penalty=cl.fall_penalty)
    out = design_out_dir(root, mass, int(cfg.seed))
    out = out.with_name(f"{out.name}_closed_loop")
    print(f"[optimize] closed loop, +{mass:g} kg -> {out}")
    bo = design.bo
    bo.eval_batch_size = max(int(bo.eval_batch_size), int(cl.candidates))  # fill the batched simulation
    info = {"objective": "closed_loop", "policy": str(checkpoint), "robots_per_candidate": cl.robots,
            "duration_s": cl.duration_s, "command": list(cfg.rollout.command),
            "torque_limit": recording_torque_limit(cfg), "energy_model": design.objective.energy_model,
            "alpha": design.objective.alpha, "fall_penalty": cl.fall_penalty}
    result = run_bo(objective, DesignBounds.from_config(design.bounds), bo, out, added_mass=mass,
                    objective_info=info)
    print(f"[optimize] closed loop +{mass:g} kg: best J = {result.cost:.4f} after {result.n_evaluations} "
          f"evaluations ({objective.n_evaluations} simulated in this call)")
    return out / "theta.json"


@stage_main
def main(cfg: DictConfig) -> None:
    """BO of the PEA design per added mass: ``python -m legged_design.optimize``."""
    run_optimize(cfg)


if __name__ == "__main__":
    main()
