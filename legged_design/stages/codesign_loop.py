"""Stage ``codesign_loop``: alternate replay BO and fine-tuning until the design stops moving.

The paper's replay objective assumes the policy walks the same with the spring as without it. The co-design loop
drops that assumption without a design-conditioned policy: starting from the replay design at
``retrain.design_mass`` (``design/mass_<m>/theta.json``, round 0), each round

1. fine-tunes the policy with the current design (control type S, ``codesign.fine_tune_iterations`` at the
   design mass, from the previous round's policy: round 1 from the policy the roll-out was recorded with),
2. rolls it out with that spring at the design mass (``rollout`` settings) and stores the **joint** torque the
   gait needs, motor plus spring, τ = τ_m + τ_s(θ_k): the replay model τ_m' = τ + K'q − c' then predicts the
   motor torque of any other design θ' on this gait (and gives back the recorded motor torque for θ' = θ_k),
3. runs the replay BO (``design.bo``) on that roll-out for the next design,

and stops when the design moved less than ``codesign.tolerance`` (largest change of a parameter, as a fraction
of its range in the design box) or after ``codesign.max_rounds`` rounds. Every step of a round is kept under
``<run_dir>/codesign_loop/round_<k>/`` (``policy/``, ``rollout.npz``, ``design/``) and skipped when done, so a
killed loop resumes where it stopped. Writes ``codesign_loop/loop.json``.
"""

from __future__ import annotations

import copy
import json
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from legged_design.config.design import DesignConfig, validate_design_config
from legged_design.design.params import DesignBounds, theta_to_dict
from legged_design.design.rollout_file import RolloutFormatError, load_rollout, save_rollout
from legged_design.envs.springs import read_theta_file
from legged_design.errors import ConfigError
from legged_design.paths import RunPaths
from legged_design.rl import resolve_checkpoint
from legged_design.stages.common import seed_everything, set_torch_threads, stage_main, write_json
from legged_design.stages.optimize import optimize_rollout
from legged_design.stages.rollout import fixed_mass_fine_tune_config, record_with_spring, rollout_meta
from legged_design.stages.train import run_training


def design_move(bounds: DesignBounds, theta_a: np.ndarray, theta_b: np.ndarray) -> float:
    """Largest change of one parameter between two designs, as a fraction of its range in the box."""
    return float(np.max(np.abs(bounds.to_unit(np.asarray(theta_b)) - bounds.to_unit(np.asarray(theta_a)))))


def run_codesign_loop(cfg: DictConfig) -> dict[str, Any]:
    paths = RunPaths.of(cfg)
    cc = cfg.codesign
    if int(cc.max_rounds) < 1 or float(cc.tolerance) < 0 or int(cc.fine_tune_iterations) < 1:
        raise ConfigError(f"codesign.max_rounds={cc.max_rounds} and codesign.fine_tune_iterations="
                          f"{cc.fine_tune_iterations} must be >= 1, codesign.tolerance={cc.tolerance} >= 0")
    seed_everything(int(cfg.seed))
    set_torch_threads(int(cfg.train.torch_threads))
    mass = float(cfg.retrain.design_mass)
    design: DesignConfig = OmegaConf.to_object(cfg.design)
    design.bo.seed = int(cfg.seed)
    design.added_mass = mass
    validate_design_config(design, prefix="design")
    bounds = DesignBounds.from_config(design.bounds)
    start = paths.theta(mass, int(cfg.seed))
    theta = read_theta_file(start)  # round 0: the replay design (a clear error names make optimize when missing)
    policy_dir = paths.recorded_policy(mass)
    checkpoint = resolve_checkpoint("", policy_dir, "rollout")
    root = paths.codesign_loop
    rounds: list[dict[str, Any]] = [{"round": 0, "theta": theta.tolist(), "design_file": str(start)}]
    converged = False
    for k in range(1, int(cc.max_rounds) + 1):
        rd = root / f"round_{k}"
        rd.mkdir(parents=True, exist_ok=True)
        design_in = rd / "design_in.json"
        if not design_in.is_file():
            design_in.write_text(json.dumps(theta_to_dict(theta), indent=2))
        # 1. fine-tune with the current design (run_training resumes a killed run)
        c = fixed_mass_fine_tune_config(cfg, mass, checkpoint, int(cc.fine_tune_iterations), design_in,
                                        purpose="the co-design loop")
        stage = str((rd / "policy").relative_to(paths.root))
        summary_file = rd / "policy" / "summary.json"
        if not (summary_file.is_file()
                and json.loads(summary_file.read_text())["iterations"] >= int(cc.fine_tune_iterations)):
            print(f"[codesign-loop] round {k}: fine-tune {cc.fine_tune_iterations} iterations with {design_in}")
            run_training(c, stage=stage)
        checkpoint = resolve_checkpoint("", rd / "policy", "codesign-loop")
        # 2. roll out with the spring
        rollout = rd / "rollout.npz"
        try:
            load_rollout(rollout)
        except RolloutFormatError:
            print(f"[codesign-loop] round {k}: roll-out with the spring at +{mass:g} kg -> {rollout}")
            arrays, tracking = record_with_spring(cfg, OmegaConf.load(rd / "policy" / "config.yaml"),
                                                  checkpoint, mass)
            save_rollout(rollout, arrays, rollout_meta(cfg, checkpoint, mass, tracking, design_in))
        # 3. replay BO on the new gait (resumes from its history)
        result = optimize_rollout(rollout, copy.deepcopy(design), rd / "design", cost_maps=False)
        new_theta = np.asarray(result.theta, dtype=np.float64)
        move = design_move(bounds, theta, new_theta)
        rounds.append({"round": k, "theta": new_theta.tolist(), "cost_replay": float(result.cost),
                       "move": move, "design_file": str(rd / "design" / "theta.json"), "policy": str(checkpoint)})
        print(f"[codesign-loop] round {k}: design moved {100 * move:.1f} % of the box (tolerance "
              f"{100 * float(cc.tolerance):g} %), replay J {result.cost:.4f}")
        theta = new_theta
        if move < float(cc.tolerance):
            converged = True
            break
    out = {"design_mass": mass, "tolerance": float(cc.tolerance), "converged": converged, "rounds": rounds,
           "theta": theta.tolist(), "design": theta_to_dict(theta), "policy": str(checkpoint)}
    (root / "theta.json").write_text(json.dumps({**theta_to_dict(theta), "added_mass": mass,
                                                 "rounds": len(rounds) - 1, "converged": converged}, indent=2))
    write_json(root / "loop.json", out)
    return out


@stage_main
def main(cfg: DictConfig) -> None:
    """The co-design loop: ``python -m legged_design.stages.codesign_loop``."""
    run_codesign_loop(cfg)


if __name__ == "__main__":
    main()
