"""The headline metrics against the training budget: payload capacity and maximum forward velocity of every kept
checkpoint of each retraining run, PEA against each no-spring variant at every budget.

A retraining run keeps ``model_<k>.pt`` every ``train.save_interval`` iterations; the checkpoint ``model_<k>`` has
had k + 1 PPO updates (``iterations`` below). :func:`budget_checkpoints` takes the ones whose k is a multiple of
``budget.every`` and the run's last. Each is measured with the payload protocol and the velocity protocol of the
evaluation stages (:mod:`legged_design.analysis.payload`, :mod:`legged_design.analysis.velocity`: the task
definition of :mod:`legged_design.analysis.task`, capacity and maximum monotone), without the envelope-off sweep,
and kept beside the run in ``budget/model_<k>.json`` (keyed by the checkpoint's SHA-256 and both protocols, so a
longer run measures only its new checkpoints). Beside the maximum velocity stands the top of the forward range the
run's speed curriculum had reached at that checkpoint (:func:`~legged_design.analysis.velocity.curriculum_top`),
and the maximum is flagged when the command that ends it lies above that top: censored by training, not by the
robot.

At every budget present in every run (:func:`budget_table`), per metric: each variant's mean ± Student-t 95 % CI
over seeds, and PEA against each no-spring variant seed by seed (same seed, same budget): the paired difference
with its Student-t interval, the paired bootstrap interval and the probability of improvement
(:func:`~legged_design.analysis.stats.pea_statistics`). A capacity of ``None`` (the policy fails at 0 kg already)
counts as 0 kg, as in the payload stage's ``mean_failed_as_0``; a maximum velocity of 0 m/s means the first
positive command fails.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from legged_design.analysis.payload import measure_payload
from legged_design.analysis.stats import mean_ci95, paired_difference, pea_statistics
from legged_design.analysis.sweep_cache import cached_sweep, plain
from legged_design.analysis.variants import PEA, headline_variant, no_spring_present, variant_color, variant_of
from legged_design.analysis.velocity import measure_velocity
from legged_design.config.evaluation import StatsConfig
from legged_design.errors import ConfigError
from legged_design.rl import checkpoint_iteration, checkpoints

#: Per-checkpoint cache directory, in the run's directory.
CACHE_DIR = "budget"

#: The metrics of one checkpoint the table and the figure carry, with their units.
CAPACITY_METRICS = {"capacity_kg": "kg", "capacity_falls_only_kg": "kg"}


def iterations_trained(checkpoint: str | Path) -> int:
    """PPO updates behind ``model_<k>.pt``: k + 1 (the first checkpoint is written after the first update)."""
    return checkpoint_iteration(checkpoint) + 1


def budget_checkpoints(train_dir: str | Path, every: int) -> list[Path]:
    """The kept checkpoints of ``train_dir`` whose iteration k is a multiple of ``every``, and the last one, in
    iteration order. A run with checkpoints but none at such a k besides the last names ``budget.every`` and
    ``train.save_interval``; a run with no checkpoint names the directory."""
    kept = checkpoints(train_dir)
    if not kept:
        raise ConfigError(f"{train_dir} holds no model_<it>.pt checkpoint; retrain it first (make retrain)")
    chosen = [p for p in kept[:-1] if checkpoint_iteration(p) % int(every) == 0] + [kept[-1]]
    if len(chosen) == 1 and len(kept) > 1:
        raise ConfigError(f"budget.every={every} matches no checkpoint of {train_dir} but the last; make it a "
                          "multiple of the run's train.save_interval")
    return chosen


def checkpoint_metrics(payload: dict[str, Any], velocity: dict[str, Any]) -> dict[str, Any]:
    """The budget curves' figures of one checkpoint from its payload sweep (:func:`measure_payload`) and velocity
    sweep (:func:`measure_velocity`): overall capacity by the task and by falls alone, per command, and per mass
    the maximum velocity (task, falls only), the command it was reached at and whether the sweep's top or the
    curriculum's top at this checkpoint censors it (``curriculum_top``:
    :func:`~legged_design.analysis.velocity.curriculum_top`)."""
    per_mass = {mass: {key: m.get(key) for key in ("max_velocity", "max_velocity_falls_only", "max_velocity_command",
                                                  "censored_by_v_max", "censored_by_curriculum")}
                for mass, m in velocity["masses"].items()}
    return {
        "capacity_kg": payload["capacity_kg"], "capacity_falls_only_kg": payload["capacity_falls_only_kg"],
        "per_command_capacity_kg": {c: v["capacity_kg"] for c, v in payload["commands"].items()},
        "max_velocity": per_mass, "curriculum_top": velocity.get("curriculum_max_lin_vel_x"),
    }


def measure_checkpoint(train_dir: Path, checkpoint: Path, pc: Any, vc: Any, torch_threads: int = 0
                       ) -> dict[str, Any]:
    """:func:`checkpoint_metrics` of one checkpoint, measured (no cache)."""
    payload = measure_payload(train_dir, checkpoint, pc, torch_threads)
    velocity = measure_velocity(train_dir, checkpoint, vc, torch_threads)
    return {"checkpoint": str(checkpoint), "iterations": iterations_trained(checkpoint),
            **checkpoint_metrics(payload, velocity)}


def run_budget_curve(train_dir: Path, every: int, pc: Any, vc: Any, torch_threads: int = 0) -> dict[int, Any]:
    """Every checkpoint of :func:`budget_checkpoints` measured (or read back from ``budget/model_<k>.json``),
    by iterations trained."""
    out = {}
    chosen = budget_checkpoints(train_dir, every)
    for i, ckpt in enumerate(chosen):
        print(f"[budget] {train_dir.name}: {ckpt.name} ({i + 1}/{len(chosen)})")
        protocol = {"payload": plain(pc), "velocity": plain(vc)}
        out[iterations_trained(ckpt)] = cached_sweep(
            train_dir, ckpt, protocol, f"{CACHE_DIR}/{ckpt.stem}.json",
            lambda ckpt=ckpt: measure_checkpoint(train_dir, ckpt, pc, vc, torch_threads))
    return out


def metric_values(curve: dict[int, Any], metric: str) -> dict[int, float]:
    """One metric of a run's curve by iterations: ``capacity_kg`` / ``capacity_falls_only_kg`` (None counted as 0
    kg) or ``max_velocity@<mass>`` / ``max_velocity_falls_only@<mass>`` (m/s at that added mass)."""
    out = {}
    for it, m in curve.items():
        if "@" in metric:
            name, mass = metric.split("@")
            value = m["max_velocity"][mass][name]
        else:
            value = m[metric]
        out[int(it)] = 0.0 if value is None else float(value)
    return out


def metric_names(masses: Sequence[str]) -> dict[str, str]:
    """Every metric of the table with its unit: both capacities and, per velocity mass, both maxima."""
    names = dict(CAPACITY_METRICS)
    for mass in masses:
        names[f"max_velocity@{mass}"] = "m/s"
        names[f"max_velocity_falls_only@{mass}"] = "m/s"
    return names


def budget_table(curves: dict[str, dict[int, Any]], variants: Sequence[str], seeds: Sequence[int],
                 headline: str | None = None, stats: Any = None) -> dict[str, Any]:
    """Per metric and budget (the iterations present in every run ``<variant>_s<seed>`` of ``curves``): per
    variant mean ± 95 % CI over seeds with the per-seed values, and PEA against each no-spring variant present
    (``versus``): the paired difference (Student t) with the paired bootstrap interval and the probability of
    improvement. ``headline``: the no-spring variant of the headline comparison
    (:func:`~legged_design.analysis.variants.headline_variant`). The curriculum's top per run and budget rides
    along (``curriculum_top``)."""
    stats = StatsConfig() if stats is None else stats
    curves = {n: {int(k): c for k, c in curve.items()} for n, curve in curves.items()}  # JSON keeps them as text
    names = [f"{v}_s{int(s)}" for v in variants for s in seeds]
    missing = [n for n in names if n not in curves]
    if missing:
        raise ValueError(f"no budget curve for {missing}")
    budgets = sorted(set.intersection(*(set(int(k) for k in curves[n]) for n in names)))
    masses = sorted({m for n in names for c in curves[n].values() for m in c["max_velocity"]}, key=float)
    head = headline_variant(variants, headline)
    table: dict[str, Any] = {}
    for metric, unit in metric_names(masses).items():
        values = {n: metric_values(curves[n], metric) for n in names}
        rows = []
        for it in budgets:
            row: dict[str, Any] = {"iterations": it}
            for v in variants:
                per_seed = [values[f"{v}_s{int(s)}"][it] for s in seeds]
                mean, ci, n = mean_ci95(np.array(per_seed))
                row[v] = {"mean": mean, "ci95": ci, "seeds": n, "per_seed": per_seed}
            if head is not None:
                row["versus"] = {
                    other: {"difference": paired_difference(row[PEA]["per_seed"], row[other]["per_seed"]),
                            **pea_statistics(row[PEA]["per_seed"], row[other]["per_seed"],
                                             int(stats.bootstrap_resamples), int(stats.bootstrap_seed))}
                    for other in no_spring_present(variants)}
            rows.append(row)
        table[metric] = {"unit": unit, "rows": rows}
    top = {n: {it: curves[n][it]["curriculum_top"] for it in budgets} for n in names}
    return {"budgets": budgets, "velocity_masses": masses, "headline_baseline": head, "metrics": table,
            "curriculum_top": top}


def gap_sentence(table: dict[str, Any], metric: str) -> str | None:
    """What the budget curve of ``metric`` shows, in one sentence from its figures: PEA minus the headline
    no-spring variant at the first and the last budget, each with its paired bootstrap interval, and whether the
    gap opened, closed or held (held: the two bootstrap intervals overlap). None without a comparison."""
    head = table["headline_baseline"]
    rows = table["metrics"][metric]["rows"]
    if head is None or not rows:
        return None
    unit = table["metrics"][metric]["unit"]

    def gap(row: dict[str, Any]) -> tuple[float, list[float]]:
        b = row["versus"][head]["bootstrap_ci95"]
        return float(b["mean_difference"]), [float(x) for x in b["difference_ci95"]]

    (d0, ci0), (d1, ci1) = gap(rows[0]), gap(rows[-1])
    judged = all(np.isfinite(ci0 + ci1))
    if judged and (ci1[0] > ci0[1] or ci1[1] < ci0[0]):
        trend = "opened" if abs(d1) > abs(d0) else "closed"
    elif judged:
        trend = "held (the intervals overlap)"
    else:
        trend = "cannot be judged (fewer than two seed pairs)"

    def at(d: float, ci: list[float]) -> str:
        return f"{d:+.2f} {unit}" + (f" [{ci[0]:+.2f}, {ci[1]:+.2f}]" if judged else "")

    return (f"{metric}: PEA minus {head} {at(d0, ci0)} after {rows[0]['iterations']} iterations and {at(d1, ci1)} "
            f"after {rows[-1]['iterations']}: the gap {trend} (paired bootstrap 95 % intervals over "
            f"{rows[-1][PEA]['seeds']} seed pairs).")


def plot_budget_curves(curves: dict[str, dict[int, Any]], table: dict[str, Any], path: Path) -> Path:
    """Top row: capacity (task) and, per velocity mass, the maximum velocity against iterations: every run thin,
    each variant's mean thick with its Student-t 95 % band over seeds, the speed curriculum's top dashed beside the
    velocities. Bottom row (with a headline no-spring variant): PEA minus it seed by seed at each budget, the mean
    with its paired bootstrap 95 % interval."""
    from legged_design.analysis.plots import plt, save_figure  # sets the headless backend first

    curves = {n: {int(k): c for k, c in curve.items()} for n, curve in curves.items()}
    panels = ["capacity_kg"] + [f"max_velocity@{m}" for m in table["velocity_masses"]]
    head = table["headline_baseline"]
    rows = 2 if head is not None else 1
    fig, axes = plt.subplots(rows, len(panels), figsize=(5.2 * len(panels), 3.6 * rows), squeeze=False,
                             sharex=True)
    variants = sorted({variant_of(n) for n in curves}, key=lambda v: (v != PEA, v))
    for col, metric in enumerate(panels):
        ax = axes[0][col]
        rows_m = table["metrics"][metric]["rows"]
        x = [r["iterations"] for r in rows_m]
        for name, curve in curves.items():
            values = metric_values(curve, metric)
            ax.plot(x, [values[i] for i in x], color=variant_color(name), alpha=0.3, linewidth=0.8)
        for v in variants:
            mean = np.array([r[v]["mean"] for r in rows_m])
            ci = np.nan_to_num(np.array([r[v]["ci95"] for r in rows_m], dtype=float))
            ax.plot(x, mean, color=variant_color(f"{v}_s0"), linewidth=2, marker="o", label=v)
            ax.fill_between(x, mean - ci, mean + ci, color=variant_color(f"{v}_s0"), alpha=0.15, linewidth=0)
        unit = table["metrics"][metric]["unit"]
        if metric.startswith("max_velocity"):
            for name in curves:
                tops = [table["curriculum_top"][name][i] for i in x]
                if all(t is not None for t in tops):
                    ax.plot(x, tops, color=variant_color(name), linestyle="--", linewidth=0.8, alpha=0.6)
            ax.set_title(f"max. forward velocity, +{float(metric.split('@')[1]):g} kg (dashed: curriculum top)")
        else:
            ax.set_title("payload capacity (task)")
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        if head is not None:
            low = axes[1][col]
            b = [r["versus"][head]["bootstrap_ci95"] for r in rows_m]
            d = np.array([e["mean_difference"] for e in b], dtype=float)
            lo = np.array([e["difference_ci95"][0] for e in b], dtype=float)
            hi = np.array([e["difference_ci95"][1] for e in b], dtype=float)
            low.errorbar(x, d, yerr=np.nan_to_num(np.vstack([d - lo, hi - d])), color="k", marker="o", capsize=3)
            low.axhline(0.0, color="grey", linewidth=0.8)
            low.set_title(f"PEA − {head}, paired bootstrap 95 %")
            low.set_ylabel(unit)
            low.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("training iterations")
    return save_figure(fig, path)
