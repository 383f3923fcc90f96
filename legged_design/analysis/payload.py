"""Payload capacity: the largest added base mass a policy carries, per command and overall, and over seeds.

Protocol: ``num_envs`` robots per (command, mass) pair walk for ``duration_s`` after ``settle_s`` with no noise or
pushes, at every added mass of the grid ``0, step, 2 step, ... max``. A pair **passes** when the robots do the
command by the task definition (:mod:`legged_design.analysis.task`): at most ``max_fall_rate`` of them fell, and
the ones that stayed up stood still, walked at the commanded speed or turned the commanded way. The capacity for
one command (:func:`task_capacity`) is the largest grid mass up to which every mass passes (a failure at a lighter
mass caps it there; ``None`` when the policy fails at 0 kg already); the overall capacity
(:func:`overall_capacity`) is the smallest capacity of the ``required`` commands (stand, walk 0.3 m/s, turn
0.5 rad/s by default): a payload the robot cannot stand or turn with is not carried. The falls-only capacities
(:func:`capacity` on the fall rates alone, whatever the robots that stay up do) stay beside them
(``capacity_falls_only_kg``).

Over seeds (:func:`capacity_summary`): mean ± Student-t 95 % CI of the capacities; a seed whose policy fails
already at 0 kg counts as ``None`` and is left out of the mean (``per_seed`` shows it; ``mean_failed_as_0`` counts
it as 0 kg instead). PEA against each no-spring variant present (:func:`pea_against_baseline`; ``versus``, the
headline one also in the result's own keys): a paired Student-t interval on the per-seed log ratio of the
capacities (``pea_over_baseline``, positive capacities only) and on their difference in kg with every seed paired
(``pea_minus_baseline_kg``), the paired bootstrap intervals of both (``bootstrap_ci95``) and the probability of
improvement, a seed failing at 0 kg counted as 0 kg.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from legged_design.analysis.stats import (
    mean_ci95,
    paired_difference,
    paired_log_ratio,
    pea_statistics,
    seed_summary,
    statistics_text,
)
from legged_design.analysis.sweep_cache import cached_sweep
from legged_design.analysis.task import last_passing, task_cell, task_passes, task_value, why_fails
from legged_design.analysis.variants import PEA, headline_record, no_spring_present, variant_color
from legged_design.config.commands import EVAL_COMMANDS
from legged_design.config.evaluation import StatsConfig
from legged_design.errors import ConfigError


def largest_passing_mass(masses: Sequence[float], passes: Sequence[bool]) -> float | None:
    """Largest mass of the grid (read in increasing mass) up to which every mass passes; None when the lightest
    fails."""
    grid = sorted(zip(masses, passes, strict=True))
    last = last_passing([ok for _, ok in grid])
    return None if last is None else float(grid[last][0])


def capacity(masses: Sequence[float], fall_rates: Sequence[float], max_fall_rate: float) -> float | None:
    """The falls-only capacity: largest mass up to which every mass of the grid has a fall rate <=
    ``max_fall_rate`` (a missing rate is no pass)."""
    return largest_passing_mass(masses, [bool(np.isfinite(f) and f <= max_fall_rate) for f in fall_rates])


def task_capacity(rows: Sequence[dict[str, Any]], command: Sequence[float], task: Any) -> float | None:
    """The capacity for ``command`` under ``task``: the largest mass of ``rows`` (cells of
    :func:`~legged_design.analysis.task.task_cell` with ``added_mass``) up to which every mass passes."""
    return largest_passing_mass([r["added_mass"] for r in rows], [task_passes(r, command, task) for r in rows])


def overall_capacity(per_command: Mapping[str, float | None], required: Sequence[str]) -> float | None:
    """The smallest capacity among the required commands (None if any of them fails at the lightest mass)."""
    caps = [per_command[c] for c in required]
    return None if any(c is None for c in caps) else float(min(caps))


def mass_grid(max_mass: float, step: float) -> list[float]:
    """``0, step, 2 step, ... max_mass`` (rounded to micrograms of kg)."""
    n = int(round(max_mass / step))
    return [round(i * step, 6) for i in range(n + 1)]


def payload_sweep(env: Any, policy: Any, commands: Mapping[str, Sequence[float]], masses: Sequence[float],
                  robots: int, duration_s: float, settle_s: float, task: Any,
                  required: Sequence[str]) -> dict[str, Any]:
    """Evaluate one policy at every (command, mass) pair in one batched run of ``env`` (robots x pairs envs): per
    command the rows (task cells with their judgement, ``passes`` and ``why_fails``), the capacity by the task and
    the falls-only one; overall both."""
    from legged_design.analysis.evaluation import run_policy, tracking_summary

    pairs = [(name, float(m)) for name in commands for m in masses]
    if env.num_envs != robots * len(pairs):
        raise ValueError(f"the env has {env.num_envs} robots, the sweep needs {robots} x {len(pairs)}")
    cmd = np.repeat(np.asarray([commands[name] for name, _ in pairs], dtype=np.float64), robots, axis=0)
    mass = np.repeat([m for _, m in pairs], robots)
    run = run_policy(env, policy, cmd, mass, float(duration_s), float(settle_s))
    bound = float(task_value(task, "max_fall_rate"))
    out: dict[str, Any] = {}
    for name in commands:
        rows = []
        for i, (c, m) in enumerate(pairs):
            if c != name:
                continue
            cell = task_cell(tracking_summary(run.subset(np.arange(i * robots, (i + 1) * robots)), env.torque_limit))
            why = why_fails(cell, commands[name], task)
            rows.append({"added_mass": m, **cell, "passes": why is None, "why_fails": why})
        out[name] = {"curve": rows,
                     "capacity_kg": task_capacity(rows, commands[name], task),
                     "capacity_falls_only_kg": capacity([r["added_mass"] for r in rows],
                                                        [r["fall_rate"] for r in rows], bound),
                     "fall_rate_at_0kg": rows[0]["fall_rate"] if rows and rows[0]["added_mass"] == 0.0 else None}
    return {"commands": out,
            "capacity_kg": overall_capacity({k: v["capacity_kg"] for k, v in out.items()}, required),
            "capacity_falls_only_kg": overall_capacity({k: v["capacity_falls_only_kg"] for k, v in out.items()},
                                                       required)}


#: Per-policy cache file, in the policy's run directory.
CACHE_FILE = "payload_sweep.json"


def check_commands(commands: Sequence[str], required: Sequence[str]) -> None:
    """Refuse commands :data:`EVAL_COMMANDS` does not know, and required commands that are not swept."""
    unknown = sorted(set(commands) - set(EVAL_COMMANDS))
    if unknown or not set(required) <= set(commands):
        raise ConfigError(f"payload.commands {list(commands)} / payload.required {list(required)}: "
                          f"commands must be among {', '.join(EVAL_COMMANDS)} and required ones among the commands")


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
    commands = {name: EVAL_COMMANDS[name] for name in pc.commands}
    masses = mass_grid(float(pc.max_mass), float(pc.mass_step))
    n = int(pc.num_envs)
    env, policy = batched_policy(cfg, checkpoint, n * len(commands) * len(masses), pc.duration_s + pc.settle_s)
    result = payload_sweep(env, policy, commands, masses, n, pc.duration_s, pc.settle_s, pc.task,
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
    command's :func:`capacity_summary`, the falls-only ones where every sweep has them, and each command's fall
    rate at 0 kg."""
    falls = all("capacity_falls_only_kg" in r for r in seeds)
    out: dict[str, Any] = {"capacity_kg": capacity_summary([r["capacity_kg"] for r in seeds])}
    if falls:
        out["capacity_falls_only_kg"] = capacity_summary([r["capacity_falls_only_kg"] for r in seeds])
    out["per_command"] = {}
    for c in commands:
        entry = {"capacity_kg": capacity_summary([r["commands"][c]["capacity_kg"] for r in seeds]),
                 "fall_rate_at_0kg": seed_summary([r["commands"][c]["fall_rate_at_0kg"] for r in seeds])}
        if falls:
            entry["capacity_falls_only_kg"] = capacity_summary([r["commands"][c]["capacity_falls_only_kg"]
                                                                for r in seeds])
        out["per_command"][c] = entry
    return out


def pea_against_baseline(variants: dict[str, Any], commands: Sequence[str], baseline: str = "baseline",
                         stats: Any = None) -> dict[str, Any]:
    """Seed s of PEA against seed s of the no-spring variant ``baseline`` (same seed, same budget): the paired log
    ratio and the paired difference of the overall capacities, the paired log ratio per command, the paired
    bootstrap intervals (``bootstrap_ci95``) and the probability of improvement of the overall capacities (a seed
    failing at 0 kg counted as 0 kg), and the falls-only difference where both have it (empty without both
    variants)."""
    if "pea" not in variants or baseline not in variants:
        return {}
    stats = StatsConfig() if stats is None else stats
    pea, base = variants["pea"], variants[baseline]
    out = {
        "pea_over_baseline": paired_log_ratio(pea["capacity_kg"]["per_seed"], base["capacity_kg"]["per_seed"]),
        "pea_minus_baseline_kg": paired_difference(pea["capacity_kg"]["per_seed"], base["capacity_kg"]["per_seed"]),
        "pea_over_baseline_per_command": {
            c: paired_log_ratio(pea["per_command"][c]["capacity_kg"]["per_seed"],
                                base["per_command"][c]["capacity_kg"]["per_seed"])
            for c in commands},
        **pea_statistics(pea["capacity_kg"]["per_seed"], base["capacity_kg"]["per_seed"],
                         int(stats.bootstrap_resamples), int(stats.bootstrap_seed)),
    }
    if "capacity_falls_only_kg" in pea and "capacity_falls_only_kg" in base:
        out["pea_minus_baseline_falls_only_kg"] = paired_difference(pea["capacity_falls_only_kg"]["per_seed"],
                                                                    base["capacity_falls_only_kg"]["per_seed"])
    return out


def reference_capacity(sweep: dict[str, Any], pea_capacities: Sequence[float | None]) -> dict[str, Any]:
    """A reference policy's row (one sweep of :func:`policy_payload`, e.g. the unretrained policy the retraining
    starts from): its capacities by the task and by falls alone, per command, and PEA's seeds against it
    (``pea_minus_reference_kg``: each PEA seed's capacity minus the reference's, a failure at 0 kg counted as 0
    kg)."""
    ref = sweep["capacity_kg"]
    diffs = [(0.0 if p is None else p) - (0.0 if ref is None else ref) for p in pea_capacities]
    return {"capacity_kg": ref, "capacity_falls_only_kg": sweep.get("capacity_falls_only_kg"),
            "per_command": {c: {"capacity_kg": v["capacity_kg"],
                                "capacity_falls_only_kg": v.get("capacity_falls_only_kg")}
                            for c, v in sweep["commands"].items()},
            "pea_minus_reference_kg": seed_summary(diffs) if diffs else None,
            "checkpoint": sweep.get("checkpoint")}


def payload_result(pc: Any, runs: dict[str, dict[str, Any]], variants: Sequence[str], seeds: Sequence[int],
                   design_mass: float, headline: dict[str, Any] | None = None, stats: Any = None,
                   reference: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    """What ``eval/payload.json`` holds (less the figure): protocol, design mass, per-variant capacities over
    ``seeds`` (runs named ``<variant>_s<seed>``), per-policy sweeps, PEA against each no-spring variant present
    (``versus``) and against the headline one (``headline``, of
    :func:`~legged_design.analysis.selection.headline_no_spring`; None: the default choice) in the result's own
    keys, named in ``headline_baseline``. ``reference``: sweeps of reference policies by name (e.g. ``base``, the
    unretrained policy), each a row of :func:`reference_capacity` in ``reference``."""
    from omegaconf import OmegaConf

    commands = list(pc.commands)
    per_variant = {v: variant_capacities([runs[f"{v}_s{s}"] for s in seeds], commands) for v in variants}
    protocol = OmegaConf.to_container(pc, resolve=True) if OmegaConf.is_config(pc) else dict(pc)
    result: dict[str, Any] = {"protocol": protocol, "design_mass": float(design_mass), "variants": per_variant,
                              "runs": runs}
    if reference:
        pea = per_variant[PEA]["capacity_kg"]["per_seed"] if PEA in per_variant else []
        result["reference"] = {name: reference_capacity(sweep, pea) for name, sweep in reference.items()}
    record = headline_record(variants, headline)
    if record is not None:
        versus = {b: pea_against_baseline(per_variant, commands, b, stats) for b in no_spring_present(variants)}
        result.update(versus[record["variant"]])
        result["headline_baseline"] = record
        result["versus"] = versus
    return result


def summary_lines(result: dict[str, Any]) -> list[str]:
    """The lines the stage prints: each variant's capacity (and the falls-only one), PEA against the headline
    no-spring variant, and PEA against each no-spring variant with the bootstrap intervals and the probability of
    improvement."""
    lines = []
    for variant, v in result["variants"].items():
        c = v["capacity_kg"]
        line = f"[payload] {variant}: capacity {c['mean']:.2f} ± {c['ci95']:.2f} kg (per seed {c['per_seed']})"
        if "capacity_falls_only_kg" in v:
            f = v["capacity_falls_only_kg"]
            line += f"; falls only {f['mean']:.2f} ± {f['ci95']:.2f} kg (per seed {f['per_seed']})"
        lines.append(line)
    if "pea_over_baseline" in result:
        name = result.get("headline_baseline", {}).get("variant", "baseline")
        r = result["pea_over_baseline"]
        lines.append(f"[payload] PEA / {name} capacity: ratio {r['ratio']:.3f}, 95 % CI {r['ratio_ci95']} "
                     f"({r['pairs']} paired seeds, {r['excluded']} excluded)")
        d = result["pea_minus_baseline_kg"]
        lines.append(f"[payload] PEA - {name} capacity (a seed failing at 0 kg counted as 0 kg): {d['mean']:+.2f} "
                     f"kg, 95 % CI [{d['ci95'][0]:+.2f}, {d['ci95'][1]:+.2f}], PEA ahead in {d['wins']} of "
                     f"{d['pairs']} seeds, behind in {d['losses']}")
    for other, c in result.get("versus", {}).items():
        lines.append(f"[payload] PEA against {other}: " + statistics_text(c, "kg", other))
    for name, r in result.get("reference", {}).items():
        line = (f"[payload] reference {name}: capacity {_kg(r['capacity_kg'])} "
                f"(falls only {_kg(r['capacity_falls_only_kg'])})")
        if r["pea_minus_reference_kg"]:
            d = r["pea_minus_reference_kg"]
            line += f"; PEA minus it {d['mean']:+.2f} ± {d['ci95']:.2f} kg over {d['seeds']} seeds"
        lines.append(line)
    return lines


def _kg(value: float | None) -> str:
    return "fails at 0 kg" if value is None else f"{value:.2f} kg"


def plot_payload(runs: dict[str, dict[str, Any]], commands: Sequence[str], max_fall: float, path: Path) -> Path:
    """Fall rate against added mass per command; PEA solid, the no-spring variants dashed, one line per seed."""
    from legged_design.analysis.plots import plt, save_figure  # sets the headless backend first

    fig, axes = plt.subplots(1, len(commands), figsize=(4.2 * len(commands), 3.6), squeeze=False, sharey=True)
    for ax, command in zip(axes[0], commands, strict=True):
        for name, r in sorted(runs.items()):
            curve = r["commands"][command]["curve"]
            pea = name.startswith("pea")
            ax.plot([c["added_mass"] for c in curve], [c["fall_rate"] for c in curve], marker=".",
                    linestyle="-" if pea else "--", color=variant_color(name), alpha=0.8, label=name)
        ax.axhline(max_fall, color="k", linestyle=":", linewidth=0.8)
        ax.set_title(command)
        ax.set_xlabel("added base mass [kg]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("fall rate")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle(f"Payload: fall rate per command (pass: ≤ {100 * max_fall:g} % falls)")
    return save_figure(fig, path)
