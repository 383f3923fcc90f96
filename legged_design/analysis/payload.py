"""Payload capacity: the largest added base mass a policy carries, per command and overall, and over seeds.

Protocol: ``num_envs`` robots per (command, mass) pair walk for ``duration_s`` after ``settle_s`` with no noise or
pushes, at every added mass of the grid ``0, step, 2 step, ... max``. A pair **passes** when at most
``max_fall_rate`` of its robots fell. The capacity for one command (:func:`capacity`) is the largest grid mass up
to which every mass passes (a failure at a lighter mass caps it there; ``None`` when the policy fails at 0 kg
already); the overall capacity (:func:`overall_capacity`) is the smallest capacity of the ``required`` commands
(stand, walk 0.3 m/s, turn 0.5 rad/s by default): a payload the robot cannot stand or turn with is not carried.

Over seeds (:func:`capacity_summary`): mean ± Student-t 95 % CI of the capacities; a seed whose policy fails
already at 0 kg counts as ``None`` and is left out of the mean (``per_seed`` shows it; ``mean_failed_as_0`` counts
it as 0 kg instead). PEA against baseline (:func:`pea_against_baseline`): a paired Student-t interval on the
per-seed log ratio of the capacities (``pea_over_baseline``, positive capacities only) and on their difference in
kg with every seed paired (``pea_minus_baseline_kg``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from legged_design.analysis.stats import mean_ci95, paired_difference, paired_log_ratio, seed_summary
from legged_design.analysis.sweep_cache import cached_sweep
from legged_design.config.commands import EVAL_COMMANDS
from legged_design.errors import ConfigError

#: Command name -> (vx, vy, yaw rate): the one registry of named evaluation commands.
COMMANDS = EVAL_COMMANDS


def capacity(masses: Sequence[float], fall_rates: Sequence[float], max_fall_rate: float) -> float | None:
    """Largest mass up to which every mass of the (increasing) grid has a fall rate <= ``max_fall_rate``."""
    best = None
    for m, f in sorted(zip(masses, fall_rates, strict=True)):
        if not (np.isfinite(f) and f <= max_fall_rate):
            break
        best = float(m)
    return best


def overall_capacity(per_command: Mapping[str, float | None], required: Sequence[str]) -> float | None:
    """The smallest capacity among the required commands (None if any of them fails at the lightest mass)."""
    caps = [per_command[c] for c in required]
    return None if any(c is None for c in caps) else float(min(caps))


def mass_grid(max_mass: float, step: float) -> list[float]:
    """``0, step, 2 step, ... max_mass`` (rounded to micrograms of kg)."""
    n = int(round(max_mass / step))
    return [round(i * step, 6) for i in range(n + 1)]


def payload_sweep(env: Any, policy: Any, commands: Mapping[str, Sequence[float]], masses: Sequence[float],
                  robots: int, duration_s: float, settle_s: float, max_fall_rate: float,
                  required: Sequence[str]) -> dict[str, Any]:
    """Evaluate one policy at every (command, mass) pair in one batched run of ``env`` (robots x pairs envs)."""
    from legged_design.analysis.evaluation import run_policy

    pairs = [(name, float(m)) for name in commands for m in masses]
    if env.num_envs != robots * len(pairs):
        raise ValueError(f"the env has {env.num_envs} robots, the sweep needs {robots} x {len(pairs)}")
    cmd = np.repeat(np.asarray([commands[name] for name, _ in pairs], dtype=np.float64), robots, axis=0)
    mass = np.repeat([m for _, m in pairs], robots)
    run = run_policy(env, policy, cmd, mass, float(duration_s), float(settle_s))
    out: dict[str, Any] = {}
    for name in commands:
        rows = []
        for i, (c, m) in enumerate(pairs):
            if c != name:
                continue
            sel = slice(i * robots, (i + 1) * robots)
            ok = run.alive[:, sel] & ~run.fell[None, sel]
            vx = run.base_lin_vel[:, sel, 0]
            yaw = run.base_ang_vel[:, sel, 2]
            rows.append({"added_mass": m, "fall_rate": float(run.fell[sel].mean()),
                         "vx_mean": float(vx[ok].mean()) if ok.any() else None,
                         "yaw_mean": float(yaw[ok].mean()) if ok.any() else None})
        out[name] = {"curve": rows,
                     "capacity_kg": capacity([r["added_mass"] for r in rows], [r["fall_rate"] for r in rows],
                                             max_fall_rate),
                     "fall_rate_at_0kg": rows[0]["fall_rate"] if rows and rows[0]["added_mass"] == 0.0 else None}
    return {"commands": out, "capacity_kg": overall_capacity({k: v["capacity_kg"] for k, v in out.items()},
                                                             required)}


#: Per-policy cache file, in the policy's run directory.
CACHE_FILE = "payload_sweep.json"


def check_commands(commands: Sequence[str], required: Sequence[str]) -> None:
    """Refuse commands :data:`COMMANDS` does not know, and required commands that are not swept."""
    unknown = sorted(set(commands) - set(COMMANDS))
    if unknown or not set(required) <= set(commands):
        raise ConfigError(f"payload.commands {list(commands)} / payload.required {list(required)}: "
                          f"commands must be among {', '.join(COMMANDS)} and required ones among the commands")


def policy_payload(train_dir: Path, pc: Any, torch_threads: int = 0) -> dict[str, Any]:
    """The payload sweep of the policy trained in ``train_dir`` (its own saved configuration).

    The result is kept in ``<train_dir>/payload_sweep.json`` with the checkpoint's SHA-256 and the protocol, and
    reused while both match: a killed stage, or one rerun with more seeds, sweeps only what is new.
    """
    from legged_design.analysis.policy_sweep import policy_checkpoint

    checkpoint = policy_checkpoint(train_dir)
    return cached_sweep(train_dir, checkpoint, pc, CACHE_FILE,
                        lambda: measure_payload(train_dir, checkpoint, pc, torch_threads))


def measure_payload(train_dir: Path, checkpoint: Path, pc: Any, torch_threads: int = 0) -> dict[str, Any]:
    """The sweep of :func:`policy_payload`, always measured (no cache)."""
    from legged_design.analysis.closed_loop import load_train_config
    from legged_design.analysis.policy_sweep import batched_policy, set_torch_threads

    cfg = load_train_config(train_dir)
    set_torch_threads(torch_threads)
    check_commands(list(pc.commands), list(pc.required))
    commands = {name: COMMANDS[name] for name in pc.commands}
    masses = mass_grid(float(pc.max_mass), float(pc.mass_step))
    n = int(pc.num_envs)
    env, policy = batched_policy(cfg, checkpoint, n * len(commands) * len(masses), pc.duration_s + pc.settle_s)
    result = payload_sweep(env, policy, commands, masses, n, pc.duration_s, pc.settle_s, pc.max_fall_rate,
                           list(pc.required))
    result["checkpoint"] = str(checkpoint)
    return result


def capacity_summary(values: Sequence[float | None]) -> dict[str, Any]:
    """:func:`~legged_design.analysis.stats.seed_summary` of capacities, plus their mean with the seeds that fail
    at 0 kg (``None``) counted as 0 kg: the plain mean leaves those seeds out, which flatters a variant that has
    them."""
    floor, floor_ci, _ = mean_ci95(np.array([0.0 if v is None else v for v in values], dtype=float))
    return {**seed_summary(values), "failed_at_0kg": sum(v is None for v in values), "mean_failed_as_0": floor,
            "ci95_failed_as_0": floor_ci}


def variant_capacities(seeds: Sequence[dict[str, Any]], commands: Sequence[str]) -> dict[str, Any]:
    """One variant over its seeds' sweeps (results of :func:`policy_payload`): the overall capacity's and each
    command's :func:`capacity_summary`, and each command's fall rate at 0 kg."""
    return {
        "capacity_kg": capacity_summary([r["capacity_kg"] for r in seeds]),
        "per_command": {c: {"capacity_kg": capacity_summary([r["commands"][c]["capacity_kg"] for r in seeds]),
                            "fall_rate_at_0kg": seed_summary([r["commands"][c]["fall_rate_at_0kg"] for r in seeds])}
                        for c in commands},
    }


def pea_against_baseline(variants: dict[str, Any], commands: Sequence[str]) -> dict[str, Any]:
    """Seed s of PEA against seed s of the baseline (same seed, same budget): the paired log ratio and the paired
    difference of the overall capacities, and the paired log ratio per command (empty without both variants)."""
    if "pea" not in variants or "baseline" not in variants:
        return {}
    pea, base = variants["pea"], variants["baseline"]
    return {
        "pea_over_baseline": paired_log_ratio(pea["capacity_kg"]["per_seed"], base["capacity_kg"]["per_seed"]),
        "pea_minus_baseline_kg": paired_difference(pea["capacity_kg"]["per_seed"], base["capacity_kg"]["per_seed"]),
        "pea_over_baseline_per_command": {
            c: paired_log_ratio(pea["per_command"][c]["capacity_kg"]["per_seed"],
                                base["per_command"][c]["capacity_kg"]["per_seed"])
            for c in commands},
    }


def payload_result(pc: Any, runs: dict[str, dict[str, Any]], variants: Sequence[str], seeds: Sequence[int],
                   design_mass: float) -> dict[str, Any]:
    """What ``eval/payload.json`` holds (less the figure): protocol, design mass, per-variant capacities over
    ``seeds`` (runs named ``<variant>_s<seed>``), per-policy sweeps and PEA against baseline."""
    from omegaconf import OmegaConf

    commands = list(pc.commands)
    per_variant = {v: variant_capacities([runs[f"{v}_s{s}"] for s in seeds], commands) for v in variants}
    protocol = OmegaConf.to_container(pc, resolve=True) if OmegaConf.is_config(pc) else dict(pc)
    return {"protocol": protocol, "design_mass": float(design_mass), "variants": per_variant, "runs": runs,
            **pea_against_baseline(per_variant, commands)}


def summary_lines(result: dict[str, Any]) -> list[str]:
    """The lines the stage prints: each variant's capacity, and PEA against baseline."""
    lines = []
    for variant, v in result["variants"].items():
        c = v["capacity_kg"]
        lines.append(f"[payload] {variant}: capacity {c['mean']:.2f} ± {c['ci95']:.2f} kg (per seed {c['per_seed']})")
    if "pea_over_baseline" in result:
        r = result["pea_over_baseline"]
        lines.append(f"[payload] PEA / baseline capacity: ratio {r['ratio']:.3f}, 95 % CI {r['ratio_ci95']} "
                     f"({r['pairs']} paired seeds, {r['excluded']} excluded)")
        d = result["pea_minus_baseline_kg"]
        lines.append(f"[payload] PEA - baseline capacity (a seed failing at 0 kg counted as 0 kg): {d['mean']:+.2f} "
                     f"kg, 95 % CI [{d['ci95'][0]:+.2f}, {d['ci95'][1]:+.2f}], PEA ahead in {d['wins']} of "
                     f"{d['pairs']} seeds, behind in {d['losses']}")
    return lines


def plot_payload(runs: dict[str, dict[str, Any]], commands: Sequence[str], max_fall: float, path: Path) -> Path:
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
