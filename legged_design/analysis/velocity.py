"""Maximum forward velocity of a policy: the sweep of forward commands, the definition, the table over seeds.

Protocol (it flatters neither side): every policy is evaluated with the same sweep of forward commands
``v_min … v_max`` in steps of ``v_step`` (vy = yaw = 0), ``num_envs`` robots per command, ``settle_s`` of settling
and then ``duration_s`` of measurement, at each mass of ``velocity.masses``, without noise, pushes or friction
randomisation. All commands run in one batch (robots × commands environments).

The **maximum forward velocity** (:func:`max_velocity`) is monotone in the command and judged by the task
definition (:mod:`legged_design.analysis.task`): from the first positive command up, the largest command up to
which every command is walked (few enough falls, and the robots that stay up walk at that speed, straight); the
maximum is the mean v_x measured there (over robots that did not fall, body frame), 0 m/s when the first positive
command fails. It is flagged ``censored_by_v_max`` when that command is the sweep's top (a faster sweep might find
more) and ``censored_by_curriculum`` when the command that ends the run (the first failing one, or the top)
lies above the forward range the run's speed curriculum had reached when the checkpoint was written
(:func:`curriculum_top`; None without a record): the policy failed at a speed it was never trained for, so the
maximum measures the training budget as much as the robot.
The falls-only maximum, the highest mean v_x among commands with at most ``max_fall_rate`` falls, stays beside it
(``max_velocity_falls_only``, :func:`max_velocity_falls_only`). The curriculum's converged forward range (the
paper's measure) is reported too. Seeds give mean ± 95 % CI (Student t); PEA against each no-spring variant present
(``versus``; the headline one also in the row's own keys): the gain of the means, the paired gains seed by seed,
a paired Student-t interval on the per-seed log ratio (``log_ratio_paired``), the paired bootstrap intervals of the
mean difference and log ratio (``bootstrap_ci95``) and the probability of improvement. At
``velocity.envelope_off_masses`` the sweep runs again with the motor's torque-speed envelope off: the velocity the
real motor limits cost (``envelope_off``), beside how often the envelope bound the motors at the maximum
(``envelope_binding_at_max``).
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from legged_design.analysis.closed_loop import load_train_config
from legged_design.analysis.evaluation import run_policy, tracking_summary
from legged_design.analysis.policy_sweep import batched_policy, policy_checkpoint, set_torch_threads
from legged_design.analysis.stats import mean_ci95, paired_log_ratio, pea_statistics, statistics_text
from legged_design.analysis.sweep_cache import cached_sweep
from legged_design.analysis.task import last_passing, task_cell, task_value, why_fails
from legged_design.analysis.variants import PEA, headline_record, headline_variant, no_spring_present, variant_color
from legged_design.config.evaluation import StatsConfig

#: The paper's maximum velocities (converged curriculum ranges after 10 000 iterations).
PAPER = {"baseline_m_s": 2.5083, "pea_m_s": 2.9876, "gain_percent": 19.11}

#: Per-policy cache file, in the policy's run directory.
CACHE_FILE = "velocity_sweep.json"


def velocity_commands(vc: Any) -> np.ndarray:
    """The forward commands of the sweep: ``v_min … v_max`` (inclusive) in steps of ``v_step``."""
    return np.round(np.arange(vc.v_min, vc.v_max + 1e-9, vc.v_step), 6)


def _qualifies(row: dict[str, Any], max_fall_rate: float) -> bool:
    v = row["vx_mean"]
    return row["fall_rate"] <= max_fall_rate and v is not None and bool(np.isfinite(v))


def max_velocity_falls_only(curve: Sequence[dict[str, Any]], max_fall_rate: float) -> dict[str, Any]:
    """The falls-only maximum of one velocity curve (rows in increasing command order, each with ``fall_rate`` and
    ``vx_mean``), by the bound of falls alone: the highest mean v_x among commands where at most
    ``max_fall_rate`` of the robots fell and the mean is finite (0 m/s when none qualifies, or when the highest
    mean is a backward drift: a forward maximum is never below standing), whatever the
    commands between; ``censored_by_v_max``: the top command qualifies. ``envelope_binding_at_max``: the row's
    ``motor_envelope_binding_fraction`` at the maximum (None without a maximum)."""
    ok = [r for r in curve if _qualifies(r, max_fall_rate)]
    censored = bool(ok) and ok[-1] is curve[-1]
    best = max(ok, key=lambda r: r["vx_mean"], default=None)
    return {
        # no command with few enough falls: the policy cannot walk reliably at this mass, 0 m/s
        "max_velocity": max(float(best["vx_mean"]), 0.0) if best else 0.0,
        "censored_by_v_max": censored,
        # how often the torque-speed envelope bound the motors on the fastest qualifying command
        "envelope_binding_at_max": best.get("motor_envelope_binding_fraction") if best else None,
    }


def _walk(v: float) -> tuple[float, float, float]:
    return (float(v), 0.0, 0.0)


def max_velocity(curve: Sequence[dict[str, Any]], task: Any, curriculum_top: float | None = None) -> dict[str, Any]:
    """The maximum forward velocity of one velocity curve (rows in increasing command order, each a cell of
    :func:`~legged_design.analysis.task.task_cell` with ``vx_cmd``) under ``task`` (the module docstring).

    ``max_velocity_command``: the command it was measured at (None when the first positive command fails);
    ``first_failure``: the first positive command that fails and why (None when none does);
    ``censored_by_curriculum``: the command that ends the run, the first failing one (or the sweep's top when
    none fails), lies above ``curriculum_top``, so the policy failed at a speed it was never trained for (None
    without it). The falls-only maximum
    (:func:`max_velocity_falls_only` at ``task.max_fall_rate``) is returned beside it.
    """
    positive = [r for r in curve if r["vx_cmd"] > 0]
    why = [why_fails(r, _walk(r["vx_cmd"]), task) for r in positive]
    last = last_passing([w is None for w in why])
    best = positive[last] if last is not None else None
    failing = 0 if last is None else last + 1
    falls = max_velocity_falls_only(curve, float(task_value(task, "max_fall_rate")))
    return {
        "max_velocity": float(best["vx_mean"]) if best else 0.0,
        "max_velocity_command": float(best["vx_cmd"]) if best else None,
        "censored_by_v_max": best is not None and best is curve[-1],
        # the command that ends the run (the first failing one, else the sweep's top) was never trained for
        "censored_by_curriculum": None if curriculum_top is None
        else bool(positive[min(failing, len(positive) - 1)]["vx_cmd"] > float(curriculum_top) + 1e-9)
        if positive else False,
        "envelope_binding_at_max": best.get("motor_envelope_binding_fraction") if best else None,
        "first_failure": {"vx_cmd": float(positive[failing]["vx_cmd"]), "why_fails": why[failing]}
        if failing < len(positive) else None,
        "max_velocity_falls_only": falls["max_velocity"],
        "censored_by_v_max_falls_only": falls["censored_by_v_max"],
    }


def velocity_curve(env: Any, policy: Any, commands: np.ndarray, robots: int, mass: float, vc: Any,
                   name: str, curriculum_top: float | None = None) -> dict[str, Any]:
    """One mass: every command on ``robots`` robots in one batch, the curve (each row a task cell with its
    judgement, ``passes`` and ``why_fails``, for the commands the task defines) and its :func:`max_velocity`."""
    cmd = np.zeros((robots * len(commands), 3))
    cmd[:, 0] = np.repeat(commands, robots)
    run = run_policy(env, policy, cmd, float(mass), float(vc.duration_s), float(vc.settle_s))
    rows = []
    for i, v in enumerate(commands):
        s = tracking_summary(run.subset(np.arange(i * robots, (i + 1) * robots)), env.torque_limit)
        row = {"vx_cmd": float(v), **task_cell(s), "vx_abs_error": s["vx_abs_error"],
               "joint_speed_abs_p99": s["joint_speed_abs_p99"],
               "motor_envelope_binding_fraction": s["motor_envelope_binding_fraction"]}
        why = why_fails(row, _walk(v), vc.task) if v >= 0 else None
        rows.append({**row, "passes": why is None if v >= 0 else None, "why_fails": why})
    best = max_velocity(rows, vc.task, curriculum_top)
    at = f"{name} at +{float(mass):g} kg"
    if best["censored_by_v_max"]:
        print(f"[velocity] warning: {at} still walks at the top command {commands[-1]:g} m/s; raise velocity.v_max "
              "for an uncensored maximum")
    if best["censored_by_curriculum"]:
        print(f"[velocity] warning: {at} walks at {best['max_velocity_command']:g} m/s, above the "
              f"{float(curriculum_top):g} m/s its speed curriculum reached")
    return {"curve": rows, **best}


def velocity_sweep(train_dir: Path, vc: Any, torch_threads: int = 0) -> dict[str, Any]:
    """Sweep forward commands for the policy trained in ``train_dir`` (its own saved configuration) at every mass
    of ``vc.masses``; with ``vc.envelope_off_masses``, again at those masses with the motor's torque-speed envelope
    switched off. Kept in ``<train_dir>/velocity_sweep.json`` and reused while checkpoint and protocol ``vc``
    match (a rerun with more seeds sweeps only the new ones)."""
    checkpoint = policy_checkpoint(train_dir)
    return cached_sweep(train_dir, checkpoint, vc, CACHE_FILE,
                        lambda: measure_velocity(train_dir, checkpoint, vc, torch_threads))


def curriculum_top(train_dir: Path, checkpoint: Path | None = None) -> float | None:
    """The top of the forward range the run's speed curriculum had reached when ``checkpoint`` was written: at a
    ``model_<k>.pt``, :func:`curriculum_top_at` iteration k; otherwise (or without a progress record) the run's
    last (``curriculum.json``: ``lin_vel_x[1]``, written by the training at every iteration). None without
    either."""
    match = re.search(r"model_(\d+)\.pt$", Path(checkpoint).name) if checkpoint is not None else None
    if match is not None:
        top = curriculum_top_at(train_dir, int(match.group(1)))
        if top is not None:
            return top
    path = Path(train_dir) / "curriculum.json"
    return float(json.loads(path.read_text())["lin_vel_x"][1]) if path.is_file() else None


def curriculum_top_at(train_dir: str | Path, iteration: int) -> float | None:
    """The top of the forward range the run's speed curriculum had reached at ``iteration``: the
    ``Curriculum/max_lin_vel_x`` of the last record of ``progress.jsonl`` at or before it (the first record for an
    iteration before the run's first). None without a record that has it."""
    path = Path(train_dir) / "progress.jsonl"
    if not path.is_file():
        return None
    value, first = None, None
    for line in path.read_text().splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut by a killed run
        top = record.get("Curriculum/max_lin_vel_x")
        if top is None:
            continue
        first = float(top) if first is None else first
        if int(record["iteration"]) <= int(iteration):
            value = float(top)
    return value if value is not None else first


def measure_velocity(train_dir: Path, checkpoint: Path, vc: Any, torch_threads: int = 0) -> dict[str, Any]:
    """The sweep of :func:`velocity_sweep`, always measured (no cache)."""
    cfg = load_train_config(train_dir)
    set_torch_threads(torch_threads)
    commands = velocity_commands(vc)
    n = int(vc.num_envs)
    seconds = vc.duration_s + vc.settle_s
    top = curriculum_top(train_dir, checkpoint)
    result: dict[str, Any] = {"checkpoint": str(checkpoint), "masses": {}}
    env, policy = batched_policy(cfg, checkpoint, n * len(commands), seconds)
    for mass in vc.masses:
        result["masses"][str(float(mass))] = velocity_curve(env, policy, commands, n, float(mass), vc, train_dir.name,
                                                            top)
    if list(vc.envelope_off_masses) and env.motor_envelope:
        off, policy_off = batched_policy(cfg, checkpoint, n * len(commands), seconds,
                                         control_overrides={"motor_envelope": False})
        result["envelope_off"] = {str(float(m)): velocity_curve(off, policy_off, commands, n, float(m), vc,
                                                                train_dir.name, top)
                                  for m in vc.envelope_off_masses}
    if top is not None:
        result["curriculum_max_lin_vel_x"] = top
    return result


def gain_percent(pea: float, baseline: float) -> float:
    """PEA over baseline in % (NaN where the baseline has no positive velocity)."""
    return 100.0 * (pea - baseline) / baseline if baseline and np.isfinite(baseline) and baseline > 0 else float("nan")


def reference_velocity(at: dict[str, Any], pea: Sequence[float] | None) -> dict[str, Any]:
    """A reference policy's entry at one mass (its curve's :func:`max_velocity` figures, e.g. the unretrained
    policy the retraining starts from) and PEA's seeds against it (``pea_minus_reference``: each PEA seed's
    maximum minus the reference's, mean ± Student-t 95 % CI)."""
    out = {k: at.get(k) for k in ("max_velocity", "max_velocity_command", "max_velocity_falls_only",
                                  "censored_by_v_max", "censored_by_curriculum")}
    if pea:
        mean, ci, n = mean_ci95(np.array([p - at["max_velocity"] for p in pea]))
        out["pea_minus_reference"] = {"mean": mean, "ci95": ci, "seeds": n}
    return out


def velocity_table(runs: dict[str, dict[str, Any]], variants: Sequence[str], seeds: Sequence[int],
                   masses: Sequence[float], headline: str | None = None, stats: Any = None,
                   reference: dict[str, dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """One row per mass: per variant the maximum velocity's mean ± 95 % CI over ``seeds`` (runs named
    ``<variant>_s<seed>``, results of :func:`velocity_sweep`), the falls-only maximum's (``falls_only``) where
    every run has it, with the motor envelope off where every run has that sweep, and PEA against each no-spring
    variant present (``versus``: :func:`pea_against_baseline`); the comparison with the headline one
    (:func:`~legged_design.analysis.variants.headline_variant` of ``headline``) is also in the row's own keys,
    named in ``headline_baseline``. ``stats``: the bootstrap's settings (:class:`StatsConfig`). ``reference``:
    sweeps of reference policies by name (e.g. ``base``), each a :func:`reference_velocity` in the row's
    ``reference``."""
    stats = StatsConfig() if stats is None else stats
    head = headline_variant(variants, headline)
    table = []
    for mass in masses:
        key = str(float(mass))
        row: dict[str, Any] = {"added_mass": float(mass)}
        for variant in variants:
            at = [runs[f"{variant}_s{s}"]["masses"][key] for s in seeds]
            values = [a["max_velocity"] for a in at]
            mean, ci, count = mean_ci95(np.array(values))
            row[variant] = {"max_velocity_mean": mean, "ci95": ci, "seeds": count, "per_seed": values,
                            "censored_seeds": sum(bool(a.get("censored_by_v_max")) for a in at)}
            if all("censored_by_curriculum" in a for a in at):
                row[variant]["censored_by_curriculum_seeds"] = sum(bool(a["censored_by_curriculum"]) for a in at)
            if all("max_velocity_falls_only" in a for a in at):
                falls = [a["max_velocity_falls_only"] for a in at]
                f_mean, f_ci, _ = mean_ci95(np.array(falls))
                row[variant]["falls_only"] = {"max_velocity_mean": f_mean, "ci95": f_ci, "per_seed": falls}
        off = [runs[f"{v}_s{s}"].get("envelope_off", {}).get(key) for v in variants for s in seeds]
        if all(o is not None for o in off):
            for variant in variants:
                values = [runs[f"{variant}_s{s}"]["envelope_off"][key]["max_velocity"] for s in seeds]
                mean, ci, _ = mean_ci95(np.array(values))
                row[variant]["envelope_off"] = {"max_velocity_mean": mean, "ci95": ci, "per_seed": values}
        if head is not None:
            pea = row[PEA]
            versus = {}
            for other in no_spring_present(variants):
                b = row[other]
                versus[other] = pea_against_baseline(pea["per_seed"], b["per_seed"], pea["max_velocity_mean"],
                                                     b["max_velocity_mean"], stats)
                if "falls_only" in pea and "falls_only" in b:
                    versus[other]["gain_percent_falls_only"] = gain_percent(pea["falls_only"]["max_velocity_mean"],
                                                                            b["falls_only"]["max_velocity_mean"])
            row.update(versus[head])
            row["headline_baseline"] = head
            row["versus"] = versus
        if reference:
            pea_values = row[PEA]["per_seed"] if PEA in row else None
            row["reference"] = {name: reference_velocity(sweep["masses"][key], pea_values)
                                for name, sweep in reference.items() if key in sweep["masses"]}
        table.append(row)
    return table


def pea_against_baseline(pea: Sequence[float], baseline: Sequence[float], pea_mean: float,
                         baseline_mean: float, stats: Any = None) -> dict[str, Any]:
    """``gain_percent`` of the means; ``gain_percent_paired``: seed s of PEA against seed s of the no-spring
    variant (same seed, same budget), mean ± 95 % CI of the per-seed gains; ``log_ratio_paired``: the paired log
    ratio; ``bootstrap_ci95`` and ``probability_of_improvement``
    (:func:`~legged_design.analysis.stats.pea_statistics`, with the settings of ``stats``)."""
    stats = StatsConfig() if stats is None else stats
    pairs = [gain_percent(p, b) for p, b in zip(pea, baseline, strict=True)]
    g_mean, g_ci, _ = mean_ci95(np.array(pairs))
    return {"gain_percent": gain_percent(pea_mean, baseline_mean),
            "gain_percent_paired": {"mean": g_mean, "ci95": g_ci, "per_seed": pairs},
            "log_ratio_paired": paired_log_ratio(list(pea), list(baseline)),
            **pea_statistics(list(pea), list(baseline), int(stats.bootstrap_resamples), int(stats.bootstrap_seed))}


def velocity_result(vc: Any, runs: dict[str, dict[str, Any]], variants: Sequence[str], seeds: Sequence[int],
                    headline: dict[str, Any] | None = None, stats: Any = None,
                    reference: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    """What ``eval/velocity.json`` holds (less the figure): protocol, table, per-policy sweeps, curriculum maxima,
    the headline no-spring variant and how it was chosen (``headline``, of
    :func:`~legged_design.analysis.selection.headline_no_spring`; None: the default choice) and the paper's
    numbers; ``reference``: sweeps of reference policies by name (:func:`velocity_table`), kept under
    ``reference_runs``."""
    table = velocity_table(runs, variants, seeds, list(vc.masses), headline["variant"] if headline else None, stats,
                           reference)
    curriculum = {k: v.get("curriculum_max_lin_vel_x") for k, v in runs.items()}
    result = {"protocol": {k: vc[k] for k in vc}, "table": table, "runs": runs,
              "curriculum_max_lin_vel_x": curriculum, "paper": PAPER}
    record = headline_record(variants, headline)
    if record is not None:
        result["headline_baseline"] = record
    if reference:
        result["reference_runs"] = reference
    return result


def summary_lines(result: dict[str, Any], variants: Sequence[str]) -> list[str]:
    """The lines the stage prints: per mass the variants' maxima (and the falls-only ones) and the gain over the
    headline no-spring variant, its paired ratio, the envelope-off maxima, and PEA against each no-spring variant
    with the bootstrap intervals and the probability of improvement."""
    lines = []
    for row in result["table"]:
        mass = f"+{row['added_mass']:g} kg"
        parts = []
        for v in variants:
            part = f"{v}: {row[v]['max_velocity_mean']:.3f} ± {row[v]['ci95']:.3f} m/s"
            if "falls_only" in row[v]:
                part += f" (falls only {row[v]['falls_only']['max_velocity_mean']:.3f})"
            parts.append(part)
        gain = row.get("gain_percent", np.nan)
        lines.append(f"[velocity] {mass}: " + ", ".join(parts)
                     + (f", gain {gain:+.1f} %" if np.isfinite(gain) else ""))
        lr = row.get("log_ratio_paired")
        if lr and lr["pairs"] > 1:
            lo, hi = lr["ratio_ci95"]
            lines.append(f"[velocity] {mass}, PEA / {row['headline_baseline']} paired over seeds: ratio "
                         f"{lr['ratio']:.3f}, 95 % CI [{lo:.3f}, {hi:.3f}] (Student t on the log ratio, "
                         f"{lr['pairs']} pairs, {lr['excluded']} excluded)")
        for variant in variants:
            if "envelope_off" in row[variant]:
                o = row[variant]["envelope_off"]
                lines.append(f"[velocity] {mass}, {variant} with the motor envelope off: "
                             f"{o['max_velocity_mean']:.3f} ± {o['ci95']:.3f} m/s")
        for other, c in row.get("versus", {}).items():
            lines.append(f"[velocity] {mass}, PEA against {other}: " + statistics_text(c, "m/s", other))
        for name, r in row.get("reference", {}).items():
            line = f"[velocity] {mass}, reference {name}: {r['max_velocity']:.3f} m/s"
            if "pea_minus_reference" in r:
                d = r["pea_minus_reference"]
                line += f"; PEA minus it {d['mean']:+.3f} ± {d['ci95']:.3f} m/s over {d['seeds']} seeds"
            lines.append(line)
    return lines


def plot_velocity_curves(runs: dict[str, dict[str, Any]], path: Path, max_fall_rate: float) -> Path:
    """Measured against commanded v_x per mass, one line per policy; commands with more than ``max_fall_rate``
    falls are left out (PEA green, baseline grey, baseline_levels blue)."""
    from legged_design.analysis.plots import plt, save_figure  # sets the headless backend first

    masses = sorted({m for r in runs.values() for m in r["masses"]}, key=float)
    fig, axes = plt.subplots(1, len(masses), figsize=(5.5 * len(masses), 4.2), squeeze=False)
    for ax, mass in zip(axes[0], masses, strict=True):
        for name, r in runs.items():
            curve = r["masses"][mass]["curve"]
            x = [c["vx_cmd"] for c in curve]
            y = [c["vx_mean"] if c["fall_rate"] <= max_fall_rate else np.nan for c in curve]
            ax.plot(x, y, marker=".", label=name, color=variant_color(name))
        lim = max(c["vx_cmd"] for r in runs.values() for c in r["masses"][mass]["curve"])
        ax.plot([0, lim], [0, lim], "k:", linewidth=0.8, label="measured = command")
        ax.set_title(f"+{float(mass):g} kg (points with ≤ {100 * max_fall_rate:g} % falls)")
        ax.set_xlabel("commanded v_x [m/s]")
        ax.set_ylabel("measured v_x [m/s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return save_figure(fig, path)
