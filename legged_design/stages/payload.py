"""Stage ``payload``: payload capacity of every retrained policy, PEA against baseline.

For each variant and seed of ``retrain``, :func:`legged_design.analysis.payload.payload_sweep` runs every
(command, mass) pair of ``payload`` (``num_envs`` robots each) in one batch. Seeds give mean ± Student-t 95 % CI
of the capacities; a seed whose policy fails already at 0 kg counts as ``None`` and is left out of the mean
(``per_seed`` shows it; ``mean_failed_as_0`` counts it as 0 kg instead). PEA against baseline: a paired
Student-t interval on the per-seed log ratio of the capacities (``pea_over_baseline``,
:func:`legged_design.analysis.stats.paired_log_ratio`, positive capacities only) and on their difference in kg
with every seed paired (``pea_minus_baseline_kg``, :func:`legged_design.analysis.stats.paired_difference`).
Writes ``<run_dir>/eval/payload.json`` and ``payload.png``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from legged_design.analysis.evaluation import eval_config
from legged_design.analysis.payload import COMMANDS, mass_grid, payload_sweep
from legged_design.analysis.stats import mean_ci95, paired_difference, paired_log_ratio, seed_summary
from legged_design.envs.legged_env import LeggedEnv
from legged_design.errors import ConfigError
from legged_design.paths import RunPaths
from legged_design.rl import load_policy, resolve_checkpoint
from legged_design.stages.common import cached_sweep, set_torch_threads, stage_main, write_json


def _capacity_summary(values: list[float | None]) -> dict[str, Any]:
    """``seed_summary`` of capacities, plus their mean with the seeds that fail at 0 kg (``None``) counted as 0 kg:
    the plain mean leaves those seeds out, which flatters a variant that has them."""
    floor, floor_ci, _ = mean_ci95(np.array([0.0 if v is None else v for v in values], dtype=float))
    return {**seed_summary(values), "failed_at_0kg": sum(v is None for v in values), "mean_failed_as_0": floor,
            "ci95_failed_as_0": floor_ci}


def policy_payload(train_dir: Path, pc: Any, torch_threads: int = 0) -> dict[str, Any]:
    """The payload sweep of the policy trained in ``train_dir`` (its own saved configuration).

    The result is kept in ``<train_dir>/payload_sweep.json`` with the checkpoint's SHA-256 and the protocol, and
    reused while both match: a killed stage, or one rerun with more seeds, sweeps only what is new.
    """
    checkpoint = resolve_checkpoint("", train_dir, "retrain")
    return cached_sweep(train_dir, checkpoint, pc, "payload_sweep.json",
                        lambda: _payload_sweep(train_dir, checkpoint, pc, torch_threads))


def _payload_sweep(train_dir: Path, checkpoint: Path, pc: Any, torch_threads: int) -> dict[str, Any]:
    cfg = OmegaConf.load(train_dir / "config.yaml")
    set_torch_threads(torch_threads)
    unknown = sorted(set(pc.commands) - set(COMMANDS))
    if unknown or not set(pc.required) <= set(pc.commands):
        raise ConfigError(f"payload.commands {list(pc.commands)} / payload.required {list(pc.required)}: "
                          f"commands must be among {', '.join(COMMANDS)} and required ones among the commands")
    commands = {name: COMMANDS[name] for name in pc.commands}
    masses = mass_grid(float(pc.max_mass), float(pc.mass_step))
    n = int(pc.num_envs)
    env = LeggedEnv(eval_config(cfg, n * len(commands) * len(masses), pc.duration_s + pc.settle_s))
    _, policy = load_policy(env, cfg.train, checkpoint)
    result = payload_sweep(env, policy, commands, masses, n, pc.duration_s, pc.settle_s, pc.max_fall_rate,
                           list(pc.required))
    result["checkpoint"] = str(checkpoint)
    return result


def evaluate_payload(cfg: DictConfig) -> dict[str, Any]:
    paths = RunPaths.of(cfg)
    pc = cfg.payload
    runs: dict[str, dict[str, Any]] = {}
    for name, d in paths.retrain_runs(cfg.retrain):
        print(f"[payload] {d}")
        runs[name] = policy_payload(d, pc, int(cfg.train.torch_threads))
    variants: dict[str, Any] = {}
    for variant in cfg.retrain.variants:
        seeds = [runs[f"{variant}_s{s}"] for s in cfg.retrain.seeds]
        variants[variant] = {
            "capacity_kg": _capacity_summary([r["capacity_kg"] for r in seeds]),
            "per_command": {c: {"capacity_kg": _capacity_summary([r["commands"][c]["capacity_kg"] for r in seeds]),
                                "fall_rate_at_0kg": seed_summary([r["commands"][c]["fall_rate_at_0kg"] for r in seeds])}
                            for c in pc.commands},
        }
    protocol = OmegaConf.to_container(pc, resolve=True)
    result = {"protocol": protocol, "design_mass": float(cfg.retrain.design_mass), "variants": variants,
              "runs": runs}
    if "pea" in variants and "baseline" in variants:
        # seed s of PEA against seed s of the baseline (same seed, same budget)
        result["pea_over_baseline"] = paired_log_ratio(variants["pea"]["capacity_kg"]["per_seed"],
                                                       variants["baseline"]["capacity_kg"]["per_seed"])
        result["pea_minus_baseline_kg"] = paired_difference(variants["pea"]["capacity_kg"]["per_seed"],
                                                            variants["baseline"]["capacity_kg"]["per_seed"])
        result["pea_over_baseline_per_command"] = {
            c: paired_log_ratio(variants["pea"]["per_command"][c]["capacity_kg"]["per_seed"],
                                variants["baseline"]["per_command"][c]["capacity_kg"]["per_seed"])
            for c in pc.commands}
    result["figure"] = str(plot_payload(runs, list(pc.commands), float(pc.max_fall_rate), paths.eval / "payload.png"))
    write_json(paths.eval / "payload.json", result)
    for variant, v in variants.items():
        c = v["capacity_kg"]
        print(f"[payload] {variant}: capacity {c['mean']:.2f} ± {c['ci95']:.2f} kg (per seed {c['per_seed']})")
    if "pea_over_baseline" in result:
        r = result["pea_over_baseline"]
        print(f"[payload] PEA / baseline capacity: ratio {r['ratio']:.3f}, 95 % CI {r['ratio_ci95']} "
              f"({r['pairs']} paired seeds, {r['excluded']} excluded)")
        d = result["pea_minus_baseline_kg"]
        print(f"[payload] PEA - baseline capacity (a seed failing at 0 kg counted as 0 kg): {d['mean']:+.2f} kg, "
              f"95 % CI [{d['ci95'][0]:+.2f}, {d['ci95'][1]:+.2f}], PEA ahead in {d['wins']} of {d['pairs']} "
              f"seeds, behind in {d['losses']}")
    return result


def plot_payload(runs: dict[str, dict[str, Any]], commands: list[str], max_fall: float, path: Path) -> Path:
    """Fall rate against added mass per command; PEA solid, baseline dashed, one line per seed."""
    from legged_design.analysis.plots import plt, save_figure  # sets the headless backend first

    fig, axes = plt.subplots(1, len(commands), figsize=(4.2 * len(commands), 3.6), squeeze=False, sharey=True)
    for ax, command in zip(axes[0], commands, strict=True):
        for name, r in sorted(runs.items()):
            curve = r["commands"][command]["curve"]
            pea = name.startswith("pea")
            ax.plot([c["added_mass"] for c in curve], [c["fall_rate"] for c in curve], marker=".",
                    linestyle="-" if pea else "--", color="tab:green" if pea else "tab:gray", alpha=0.8, label=name)
        ax.axhline(max_fall, color="k", linestyle=":", linewidth=0.8)
        ax.set_title(command)
        ax.set_xlabel("added base mass [kg]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("fall rate")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle(f"Payload: fall rate per command (pass: ≤ {100 * max_fall:g} % falls)")
    return save_figure(fig, path)


@stage_main
def main(cfg: DictConfig) -> None:
    """Payload capacity, PEA vs baseline: ``python -m legged_design.stages.payload``."""
    evaluate_payload(cfg)


if __name__ == "__main__":
    main()
