"""Stage ``cot``: cost of transport over forward velocities and added masses, PEA against baseline.

For every retrained policy (``retrain.variants`` × ``retrain.seeds``), all (velocity, mass) pairs of ``cot`` run
in one batch of ``num_envs`` robots each. Motor work is integrated exactly at the physics rate
(:mod:`legged_design.analysis.energy`): COT = W/(m g Δx) (Eq. 11), positive COT = W⁺/(m g Δx) (Eq. 12) and the
electrical COT with Joule losses, m = robot + added mass, Δx = the distance walked forward (body-frame v_x
integrated over the window). Robots that fell are excluded, and a seed counts at a pair only where at most
``cot.max_fall_rate`` of its robots fell; a variant has a COT at a pair where at least half of its seeds do
(:func:`seed_cell`). Results are means with 95 % CIs over robots (per seed) and over seeds; the turning points
are the lowest masses from which the PEA policy's COT stays below the baseline's (the paper: 1 kg for COT, 2 kg
for positive COT).

Writes ``<run_dir>/eval/cot.json`` and ``cot.png`` (Fig. 7–8 style).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from omegaconf import DictConfig, OmegaConf

from legged_design.analysis.energy import EnergyMeter, cost_of_transport
from legged_design.analysis.evaluation import eval_config, run_policy
from legged_design.analysis.stats import mean_ci95
from legged_design.envs.legged_env import LeggedEnv
from legged_design.paths import RunPaths
from legged_design.rl import load_policy, resolve_checkpoint
from legged_design.stages.common import set_torch_threads, stage_main, write_json

PAPER_TURNING_POINTS = {"cot_kg": 1.0, "positive_cot_kg": 2.0}
METRICS = ("cot", "positive_cot", "electrical_cot")


def cot_sweep(train_dir: Path, cc: Any, torch_threads: int = 0) -> dict[str, Any]:
    """COT of the policy trained in ``train_dir`` at every (velocity, mass) pair."""
    cfg = OmegaConf.load(train_dir / "config.yaml")
    checkpoint = resolve_checkpoint("", train_dir, "retrain")
    set_torch_threads(torch_threads)
    pairs = [(float(v), float(m)) for m in cc.masses for v in cc.velocities]
    n = int(cc.num_envs)
    env = LeggedEnv(eval_config(cfg, n * len(pairs), cc.duration_s + cc.settle_s))
    _, policy = load_policy(env, cfg.train, checkpoint)
    cmd = np.zeros((n * len(pairs), 3))
    cmd[:, 0] = np.repeat([v for v, _ in pairs], n)
    masses = np.repeat([m for _, m in pairs], n)
    meter = EnergyMeter(env.num_envs, env.sim_dt, env.robot.actuator)
    run = run_policy(env, policy, cmd, masses, float(cc.duration_s), float(cc.settle_s), meter=meter)
    robot_mass = mujoco.mj_getTotalmass(env.robot.load_model())
    total_mass = robot_mass + masses
    distance = run.base_lin_vel[:, :, 0].sum(axis=0) * run.dt
    values = {
        "cot": cost_of_transport(meter.work, total_mass, distance),
        "positive_cot": cost_of_transport(meter.positive_work, total_mass, distance),
        "electrical_cot": cost_of_transport(meter.positive_work + meter.joule, total_mass, distance),
    }
    rows = []
    for i, (v, m) in enumerate(pairs):
        sel = slice(i * n, (i + 1) * n)
        ok = ~run.fell[sel]
        row: dict[str, Any] = {"velocity": v, "added_mass": m, "fall_rate": float(run.fell[sel].mean()),
                               "vx_mean": float(np.mean(distance[sel][ok]) / cc.duration_s) if ok.any() else None}
        for key, x in values.items():
            mean, ci, count = mean_ci95(x[sel][ok])
            row[key] = {"mean": mean, "ci95": ci, "robots": count}
        rows.append(row)
    return {"checkpoint": str(checkpoint), "rows": rows}


def seed_cell(cells: list[dict[str, Any]], metric: str, max_fall_rate: float) -> dict[str, Any]:
    """One variant's ``metric`` at one (velocity, mass) pair from its seeds' ``cells`` (rows of :func:`cot_sweep`):
    mean and 95 % CI over the seeds that walk there (at most ``max_fall_rate`` falls), or NaN when fewer than half
    of the seeds walk. With one walking seed the CI is its robots'."""
    walking = [c for c in cells if c["fall_rate"] <= max_fall_rate and c[metric]["mean"] is not None
               and np.isfinite(c[metric]["mean"])]
    if not walking or 2 * len(walking) < len(cells):
        return {"mean": float("nan"), "ci95": float("nan"), "seeds_walking": len(walking), "seeds": len(cells)}
    mean, ci, count = mean_ci95(np.array([c[metric]["mean"] for c in walking]))
    if count == 1:
        ci = walking[0][metric]["ci95"]
    return {"mean": mean, "ci95": ci, "seeds_walking": len(walking), "seeds": len(cells)}


def turning_point(masses: list[float], pea: list[float], baseline: list[float]) -> float | None:
    """Lowest mass from which PEA stays below the baseline at every heavier mass (None if never).

    A mass where PEA walks (finite COT) and the baseline does not counts as PEA below: a robot that cannot walk
    there has no finite cost of transport. A mass where PEA does not walk counts against it, and masses where
    neither walks are left out.
    """
    decided = [(float(m), bool(np.isfinite(p) and not p >= b))  # p < b, or b not finite (NaN compares False)
               for m, p, b in zip(masses, pea, baseline, strict=True) if np.isfinite(p) or np.isfinite(b)]
    for i, (m, _) in enumerate(decided):
        if all(below for _, below in decided[i:]):
            return m
    return None


def evaluate_cot(cfg: DictConfig) -> dict[str, Any]:
    paths = RunPaths.of(cfg)
    cc = cfg.cot
    runs = {}
    for name, d in paths.retrain_runs(cfg.retrain):
        print(f"[cot] {d}")
        runs[name] = cot_sweep(d, cc, int(cfg.train.torch_threads))
    # aggregate over the seeds that walk at each pair: mean of their means, CI over them (seed_cell)
    summary: dict[str, Any] = {}
    for variant in cfg.retrain.variants:
        for metric in METRICS:
            grid = {}
            for v in cc.velocities:
                per_mass = []
                for m in cc.masses:
                    seeds = [r for name, r in runs.items() if name.startswith(variant + "_")]
                    cells = [next(row for row in r["rows"] if row["velocity"] == float(v)
                                  and row["added_mass"] == float(m)) for r in seeds]
                    per_mass.append({"mass": float(m), **seed_cell(cells, metric, float(cc.max_fall_rate))})
                grid[str(float(v))] = per_mass
            summary.setdefault(variant, {})[metric] = grid
    turning = {}
    if "pea" in summary and "baseline" in summary:
        for metric in METRICS:
            turning[metric] = {
                v: turning_point([c["mass"] for c in summary["pea"][metric][v]],
                                 [c["mean"] for c in summary["pea"][metric][v]],
                                 [c["mean"] for c in summary["baseline"][metric][v]])
                for v in summary["pea"][metric]
            }
    result = {"protocol": {k: cc[k] for k in cc}, "summary": summary, "turning_points": turning, "runs": runs,
              "paper_turning_points": PAPER_TURNING_POINTS}
    result["figure"] = str(plot_cot(summary, paths.eval / "cot.png", float(cc.max_fall_rate)))
    write_json(paths.eval / "cot.json", result)
    print(f"[cot] turning points (mass from which PEA stays below baseline): {turning}")
    return result


def plot_cot(summary: dict[str, Any], path: Path, max_fall_rate: float = 0.05) -> Path:
    """COT metrics against added mass: PEA in greens (solid), baseline in greys (dashed), darker = faster."""
    from legged_design.analysis.plots import plt, save_figure  # sets the headless backend first

    metrics = [m for m in METRICS if any(m in s for s in summary.values())]
    fig, axes = plt.subplots(1, len(metrics), figsize=(5.2 * len(metrics), 4), squeeze=False)
    styles = {"pea": ("-", plt.cm.Greens), "baseline": ("--", plt.cm.Greys)}
    titles = {"cot": "COT of the net motor work (signed: < 0 means the motors braked more than they drove)",
              "positive_cot": "positive COT (driving work only)", "electrical_cot": "electrical COT (+ Joule loss)"}
    for ax, metric in zip(axes[0], metrics, strict=True):
        for variant, data in summary.items():
            line, cmap = styles.get(variant, ("-", plt.cm.Blues))
            for k, (v, cells) in enumerate(data[metric].items()):
                m = [c["mass"] for c in cells]
                y = np.array([c["mean"] for c in cells], dtype=float)
                e = np.array([c["ci95"] for c in cells], dtype=float)
                color = cmap(0.45 + 0.5 * k / max(1, len(data[metric]) - 1))
                ax.errorbar(m, y, yerr=np.nan_to_num(e), linestyle=line, marker="o", color=color, capsize=2,
                            label=f"{variant} {float(v):.2f} m/s")
        ax.set_xlabel("added base mass [kg]")
        ax.set_ylabel(metric.replace("_", " ").replace("cot", "COT"))
        ax.set_title(titles.get(metric, metric), fontsize=8)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, ncol=2)
    fig.suptitle(f"Cost of transport, mean ± 95 % CI over the seeds that walk (≤ {100 * max_fall_rate:g} % falls; "
                 "no point: fewer than half of them do)")
    return save_figure(fig, path)


@stage_main
def main(cfg: DictConfig) -> None:
    """Cost of transport over velocities and masses: ``python -m legged_design.stages.cot``."""
    evaluate_cot(cfg)


if __name__ == "__main__":
    main()
