"""PBRS against the baseline rewards: several seeds each, the same budget, one figure and one JSON.

Trains ``rewards=pbrs`` and ``rewards=baseline`` for each seed into ``runs/<name>/rewards/<preset>_s<seed>/``,
evaluates each policy's walking (tracking error and falls at vx = 0.3 and 0.6 m/s), and writes
``runs/<name>/rewards/compare.json`` and one figure ``reward_curves.png`` (mean ± std over seeds of the episode
reward and of the forward-tracking reward per iteration, and the final tracking error per command). The presets
can run as separate processes into the same ``--name`` (``--presets pbrs`` and ``--presets baseline``); a last
call with both finds the trained runs, re-evaluates them and writes the comparison. The paper's claim to check:
PBRS converges more consistently.

    python benchmarks/compare_rewards.py --seeds 0 1 2 --iterations 150
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir

from legged_design.config import CONF_DIR
from legged_design.stages.common import write_json
from legged_design.stages.play import evaluate_walking
from legged_design.stages.train import run_training

COMMANDS = [[0.3, 0.0, 0.0], [0.6, 0.0, 0.0]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--name", default="rewards_compare")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--iterations", type=int, default=150)
    parser.add_argument("--presets", nargs="+", default=["pbrs", "baseline"])
    parser.add_argument("--overrides", nargs="*", default=[])
    args = parser.parse_args()
    root = Path("runs") / args.name / "rewards"
    curves: dict[str, list[list[dict]]] = {p: [] for p in args.presets}
    results: dict[str, list[dict]] = {p: [] for p in args.presets}
    for preset in args.presets:
        for seed in args.seeds:
            run = root / f"{preset}_s{seed}"
            with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
                cfg = compose("config", overrides=[f"rewards={preset}", f"seed={seed}", f"run_dir={run}",
                                                   f"train.max_iterations={args.iterations}", "play.video=false",
                                                   "play.export=false", f"play.commands={COMMANDS}".replace(" ", ""),
                                                   *args.overrides])
            summary = run_training(cfg)
            ev = evaluate_walking(cfg, stage="train")
            progress = [json.loads(line) for line in (run / "train" / "progress.jsonl").read_text().splitlines()]
            curves[preset].append(progress)
            results[preset].append({"seed": seed, "wall_time_s": summary.get("wall_time_s"),
                                    "commands": ev["commands"]})
    table = {}
    for preset, runs in results.items():
        err = np.array([[c["vx_abs_error"] for c in r["commands"]] for r in runs])
        falls = np.array([[c["fall_rate"] for c in r["commands"]] for r in runs])
        final_reward = np.array([np.nanmean([p["mean_episode_reward"] or np.nan for p in c[-10:]])
                                 for c in curves[preset]])
        table[preset] = {
            "vx_abs_error_mean": err.mean(0).tolist(), "vx_abs_error_std": err.std(0).tolist(),
            "fall_rate_mean": falls.mean(0).tolist(),
            "final_reward_mean": float(final_reward.mean()), "final_reward_std": float(final_reward.std()),
            "seeds": len(runs),
        }
    figure = plot_comparison(curves, table, root / "reward_curves.png")
    write_json(root / "compare.json", {"table": table, "runs": results, "iterations": args.iterations,
                                       "overrides": args.overrides, "figure": str(figure)})
    for preset, row in table.items():
        print(f"{preset:>9}: |vx err| at 0.3/0.6 m/s {np.round(row['vx_abs_error_mean'], 3)} "
              f"± {np.round(row['vx_abs_error_std'], 3)}, falls {np.round(row['fall_rate_mean'], 2)}, "
              f"final reward {row['final_reward_mean']:.2f} ± {row['final_reward_std']:.2f} (n={row['seeds']})")


def plot_comparison(curves: dict[str, list[list[dict]]], table: dict[str, dict], path: Path) -> Path:
    """One figure: episode reward and forward-tracking reward per iteration (mean ± std over seeds), and the
    final |v_x error| per command. The episode rewards of the two presets sum different terms; the tracking
    term is the same in both, so it is the curve to compare."""
    from legged_design.analysis.plots import draw_training_curves, plt, save_figure

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.2))
    draw_training_curves(axes[0], curves, "mean_episode_reward", "mean episode reward (preset's own terms)")
    draw_training_curves(axes[1], curves, "rew_tracking_lin_vel", "forward tracking reward per second")
    width = 0.8 / max(len(table), 1)
    for i, (preset, row) in enumerate(table.items()):
        x = np.arange(len(row["vx_abs_error_mean"])) + (i - (len(table) - 1) / 2) * width
        axes[2].bar(x, row["vx_abs_error_mean"], width, yerr=row["vx_abs_error_std"], capsize=4,
                    label=f"{preset} (falls {', '.join(f'{100 * f:.0f}' for f in row['fall_rate_mean'])} %)")
    axes[2].set_xticks(range(len(COMMANDS)), [f"v_x = {c[0]} m/s" for c in COMMANDS])
    axes[2].set_ylabel("final |v_x − command| [m/s] (mean ± std)")
    axes[2].grid(alpha=0.3, axis="y")
    axes[2].legend(fontsize=8)
    return save_figure(fig, path)


if __name__ == "__main__":
    main()
