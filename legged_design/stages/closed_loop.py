"""Stage ``closed_loop`` (``make closed-loop``): does the chosen design still lower J when the springs are real?

The design was optimised on roll-outs recorded without springs. At ``retrain.design_mass`` this stage measures
J (same definition as the optimiser's) in closed loop:

1. the unchanged policy the design was optimised on (``train/``, or ``rollouts/policy_mass_<m>/`` when the
   roll-outs used one policy per mass) with no spring and with the design's spring;
2. the retrained policies: ``retrain/pea_s<seed>`` (with its spring) and ``retrain/baseline_s<seed>``, at the
   design mass and at 0 kg, with means and Student-t 95 % intervals over seeds;

beside the replay prediction stored in ``theta.json``. Writes ``<run_dir>/eval/closed_loop.json``.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from legged_design.analysis.closed_loop import closed_loop_check, load_train_config
from legged_design.analysis.stats import mean_ci95
from legged_design.config.design import ObjectiveConfig
from legged_design.config.schema import recording_torque_limit
from legged_design.envs.springs import read_theta_file
from legged_design.paths import RunPaths, retrain_theta_file
from legged_design.rl import resolve_checkpoint
from legged_design.stages.common import set_torch_threads, stage_main, write_json


def check_designs(cfg: DictConfig) -> dict[str, Any]:
    paths = RunPaths.of(cfg)
    set_torch_threads(int(cfg.train.torch_threads))
    path = retrain_theta_file(cfg)
    theta = read_theta_file(path)
    doc = json.loads(path.read_text())
    objective: ObjectiveConfig = OmegaConf.to_object(cfg.design.objective)
    mass = float(cfg.retrain.design_mass)
    kwargs = {"robots": int(cfg.velocity.num_envs), "duration_s": float(cfg.rollout.duration_s),
              "settle_s": float(cfg.rollout.settle_s), "command": tuple(cfg.rollout.command),
              "torque_limit": recording_torque_limit(cfg)}
    result: dict[str, Any] = {"design": str(path), "added_mass": mass, "theta": theta.tolist(),
                              "replay_prediction": {"cost": doc.get("cost"), "parts": doc.get("parts")}}
    train_dir = paths.recorded_policy(mass)  # the policy whose roll-out the design was optimised on
    ckpt = resolve_checkpoint("", train_dir, "train")
    result["unchanged_policy_dir"] = str(train_dir)
    result["unchanged_policy"] = closed_loop_check(
        load_train_config(train_dir), ckpt, {"no_spring": np.zeros(6), "design": theta}, objective, mass, **kwargs)
    # retrained policies at the design mass and at 0 kg: a policy that never trained at the design mass
    # (its curriculum stopped short) falls there, and 0 kg is where PEA and baseline both walk
    retrained: dict[str, dict[str, Any]] = {}
    summary: dict[str, dict[str, Any]] = {}
    for m in sorted({0.0, mass}):
        at_mass: dict[str, Any] = {}
        for seed in cfg.retrain.seeds:
            for variant, design in (("pea", theta), ("baseline", np.zeros(6))):
                d = paths.retrain(variant, int(seed))
                if not (d / "config.yaml").is_file():
                    continue
                part = closed_loop_check(load_train_config(d), resolve_checkpoint("", d, "retrain"),
                                         {variant: design}, objective, m, **kwargs)
                at_mass[f"{variant}_s{seed}"] = part[variant]
        retrained[str(m)] = at_mass
        summary[str(m)] = {
            variant: {key: mean_ci95(np.array([v[key] for k, v in at_mass.items() if k.startswith(variant + "_")]))[:2]
                      for key in ("cost", "robust_max", "energy", "fall_rate")}
            for variant in ("pea", "baseline") if any(k.startswith(variant + "_") for k in at_mass)
        }
    result["retrained_policies"] = retrained
    result["retrained_summary"] = summary
    write_json(paths.eval / "closed_loop.json", result)
    u = result["unchanged_policy"]
    print(f"[closed-loop] unchanged policy, +{mass:g} kg: J no spring {u['no_spring']['cost']:.3f}, "
          f"J design {u['design']['cost']:.3f} (replay predicted {doc.get('cost')})")
    for m, at_mass in retrained.items():
        for k, v in at_mass.items():
            print(f"[closed-loop] retrained {k}, +{float(m):g} kg: J {v['cost']:.3f} (robust max "
                  f"{v['robust_max']:.3f} N·m, energy {v['energy']:.3f} W, falls {100 * v['fall_rate']:.0f} %)")
        for variant, stats in summary[m].items():
            print(f"[closed-loop] {variant}, +{float(m):g} kg, mean ± 95 % over seeds: J {stats['cost'][0]:.3f} ± "
                  f"{stats['cost'][1]:.3f}, robust max {stats['robust_max'][0]:.3f}, energy {stats['energy'][0]:.2f} W")
    return result


@stage_main
def main(cfg: DictConfig) -> None:
    """Closed-loop check of the design: ``python -m legged_design.stages.closed_loop``."""
    check_designs(cfg)


if __name__ == "__main__":
    main()
