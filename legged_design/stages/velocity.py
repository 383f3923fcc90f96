"""Stage ``velocity``: the maximum forward velocity of each retrained policy, PEA against baseline.

Protocol (it flatters neither side): every policy is evaluated with the same sweep of forward commands
``v_min … v_max`` in steps of ``v_step`` (vy = yaw = 0), ``num_envs`` robots per command, ``settle_s`` of settling
and then ``duration_s`` of measurement, at each mass of ``velocity.masses``, without noise, pushes or friction
randomisation. All commands run in one batch (robots × commands environments). The **maximum forward velocity**
is the highest mean measured v_x (over robots that did not fall, body frame) among commands where at most
``max_fall_rate`` of the robots fell (0 m/s when no command qualifies). The curriculum's converged forward range
(the paper's measure) is reported beside it. Seeds give mean ± 95 % CI (Student t); the gain is PEA over baseline
in %, also paired seed by seed, and as a paired Student-t interval on the per-seed log ratio
(``log_ratio_paired``). At ``velocity.envelope_off_masses`` the sweep runs again with the motor's torque-speed
envelope off: the velocity the real motor limits cost (``envelope_off``), beside how often the envelope bound the
motors at the fastest qualifying command (``envelope_binding_at_max``).

Writes ``<run_dir>/eval/velocity.json`` and ``<run_dir>/eval/velocity.png``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from legged_design.analysis.evaluation import eval_config, run_policy, tracking_summary
from legged_design.analysis.stats import mean_ci95, paired_log_ratio
from legged_design.envs.legged_env import LeggedEnv
from legged_design.paths import RunPaths
from legged_design.rl import load_policy, resolve_checkpoint
from legged_design.stages.common import cached_sweep, set_torch_threads, stage_main, write_json

PAPER = {"baseline_m_s": 2.5083, "pea_m_s": 2.9876, "gain_percent": 19.11}


def _sweep(env: LeggedEnv, policy: Any, commands: np.ndarray, n: int, mass: float, vc: Any,
           name: str) -> dict[str, Any]:
    """One mass: every command on ``n`` robots, the curve and the maximum velocity."""
    cmd = np.zeros((n * len(commands), 3))
    cmd[:, 0] = np.repeat(commands, n)
    run = run_policy(env, policy, cmd, float(mass), float(vc.duration_s), float(vc.settle_s))
    rows = []
    for i, v in enumerate(commands):
        s = tracking_summary(run.subset(np.arange(i * n, (i + 1) * n)), env.torque_limit)
        rows.append({"vx_cmd": float(v), "vx_mean": s["vx_mean"], "fall_rate": s["fall_rate"],
                     "vx_abs_error": s["vx_abs_error"], "joint_speed_abs_p99": s["joint_speed_abs_p99"],
                     "motor_envelope_binding_fraction": s["motor_envelope_binding_fraction"]})
    ok = [r for r in rows if r["fall_rate"] <= vc.max_fall_rate and np.isfinite(r["vx_mean"])]
    # the top command qualifying means the sweep, not the policy, set the maximum: flag it
    censored = bool(ok) and ok[-1] is rows[-1]
    if censored:
        print(f"[velocity] warning: {name} at +{float(mass):g} kg still walks at the top command "
              f"{commands[-1]:g} m/s; raise velocity.v_max for an uncensored maximum")
    best = max(ok, key=lambda r: r["vx_mean"], default=None)
    return {
        "curve": rows,
        # no command with few enough falls: the policy cannot walk reliably at this mass, 0 m/s
        "max_velocity": best["vx_mean"] if best else 0.0,
        "censored_by_v_max": censored,
        # how often the torque-speed envelope bound the motors on the fastest qualifying command
        "envelope_binding_at_max": best["motor_envelope_binding_fraction"] if best else None,
    }


def velocity_sweep(train_dir: Path, vc: Any, torch_threads: int = 0) -> dict[str, Any]:
    """Sweep forward commands for the policy trained in ``train_dir`` (its own saved configuration); with
    ``velocity.envelope_off_masses``, again at those masses with the motor's torque-speed envelope switched off."""
    checkpoint = resolve_checkpoint("", train_dir, "retrain")
    # kept with the policy and reused while checkpoint and protocol match (a rerun with more seeds sweeps the new)
    return cached_sweep(train_dir, checkpoint, vc, "velocity_sweep.json",
                        lambda: _velocity_sweep(train_dir, checkpoint, vc, torch_threads))


def _velocity_sweep(train_dir: Path, checkpoint: Path, vc: Any, torch_threads: int) -> dict[str, Any]:
    cfg = OmegaConf.load(train_dir / "config.yaml")
    set_torch_threads(torch_threads)
    commands = np.round(np.arange(vc.v_min, vc.v_max + 1e-9, vc.v_step), 6)
    n = int(vc.num_envs)
    result: dict[str, Any] = {"checkpoint": str(checkpoint), "masses": {}}
    env = LeggedEnv(eval_config(cfg, n * len(commands), vc.duration_s + vc.settle_s))
    _, policy = load_policy(env, cfg.train, checkpoint)
    for mass in vc.masses:
        result["masses"][str(float(mass))] = _sweep(env, policy, commands, n, float(mass), vc, train_dir.name)
    if list(vc.envelope_off_masses) and env.motor_envelope:
        off = LeggedEnv(eval_config(cfg, n * len(commands), vc.duration_s + vc.settle_s,
                                    control_overrides={"motor_envelope": False}))
        _, policy_off = load_policy(off, cfg.train, checkpoint)
        result["envelope_off"] = {str(float(m)): _sweep(off, policy_off, commands, n, float(m), vc, train_dir.name)
                                  for m in vc.envelope_off_masses}
    curriculum = train_dir / "curriculum.json"
    if curriculum.is_file():
        result["curriculum_max_lin_vel_x"] = json.loads(curriculum.read_text())["lin_vel_x"][1]
    return result


def evaluate_velocity(cfg: DictConfig) -> dict[str, Any]:
    paths = RunPaths.of(cfg)
    vc = cfg.velocity
    runs: dict[str, dict[str, Any]] = {}
    for name, d in paths.retrain_runs(cfg.retrain):
        print(f"[velocity] {d}")
        runs[name] = velocity_sweep(d, vc, int(cfg.train.torch_threads))
    table = []
    for mass in vc.masses:
        key = str(float(mass))
        row: dict[str, Any] = {"added_mass": float(mass)}
        for variant in cfg.retrain.variants:
            values = [runs[f"{variant}_s{s}"]["masses"][key]["max_velocity"] for s in cfg.retrain.seeds]
            mean, ci, count = mean_ci95(np.array(values))
            row[variant] = {"max_velocity_mean": mean, "ci95": ci, "seeds": count, "per_seed": values,
                            "censored_seeds": sum(bool(runs[f"{variant}_s{s}"]["masses"][key].get("censored_by_v_max"))
                                                  for s in cfg.retrain.seeds)}
        off = [runs[f"{v}_s{s}"].get("envelope_off", {}).get(key) for v in cfg.retrain.variants
               for s in cfg.retrain.seeds]
        if all(o is not None for o in off):
            for variant in cfg.retrain.variants:
                values = [runs[f"{variant}_s{s}"]["envelope_off"][key]["max_velocity"] for s in cfg.retrain.seeds]
                mean, ci, count = mean_ci95(np.array(values))
                row[variant]["envelope_off"] = {"max_velocity_mean": mean, "ci95": ci, "per_seed": values}
        if "pea" in row and "baseline" in row:
            b, p = row["baseline"]["max_velocity_mean"], row["pea"]["max_velocity_mean"]
            row["gain_percent"] = 100.0 * (p - b) / b if b and np.isfinite(b) and b > 0 else float("nan")
            # seed s of PEA against seed s of the baseline: same seed, same budget
            pairs = [100.0 * (pv - bv) / bv if bv > 0 else float("nan")
                     for pv, bv in zip(row["pea"]["per_seed"], row["baseline"]["per_seed"], strict=True)]
            g_mean, g_ci, _ = mean_ci95(np.array(pairs))
            row["gain_percent_paired"] = {"mean": g_mean, "ci95": g_ci, "per_seed": pairs}
            row["log_ratio_paired"] = paired_log_ratio(row["pea"]["per_seed"], row["baseline"]["per_seed"])
        table.append(row)
    curriculum = {k: v.get("curriculum_max_lin_vel_x") for k, v in runs.items()}
    result = {"protocol": {k: vc[k] for k in vc}, "table": table, "runs": runs,
              "curriculum_max_lin_vel_x": curriculum, "paper": PAPER}
    result["figure"] = str(plot_velocity_curves(runs, paths.eval / "velocity.png"))
    write_json(paths.eval / "velocity.json", result)
    for row in table:
        parts = [f"{v}: {row[v]['max_velocity_mean']:.3f} ± {row[v]['ci95']:.3f} m/s" for v in cfg.retrain.variants]
        print(f"[velocity] +{row['added_mass']:g} kg: " + ", ".join(parts)
              + (f", gain {row['gain_percent']:+.1f} %" if np.isfinite(row.get("gain_percent", np.nan)) else ""))
        lr = row.get("log_ratio_paired")
        if lr and lr["pairs"] > 1:
            lo, hi = lr["ratio_ci95"]
            print(f"[velocity] +{row['added_mass']:g} kg, PEA / baseline paired over seeds: ratio {lr['ratio']:.3f}, "
                  f"95 % CI [{lo:.3f}, {hi:.3f}] (Student t on the log ratio, {lr['pairs']} pairs, "
                  f"{lr['excluded']} excluded)")
        for variant in cfg.retrain.variants:
            if "envelope_off" in row[variant]:
                o = row[variant]["envelope_off"]
                print(f"[velocity] +{row['added_mass']:g} kg, {variant} with the motor envelope off: "
                      f"{o['max_velocity_mean']:.3f} ± {o['ci95']:.3f} m/s")
    return result


def plot_velocity_curves(runs: dict[str, dict[str, Any]], path: Path) -> Path:
    from legged_design.analysis.plots import plt, save_figure  # sets the headless backend first

    masses = sorted({m for r in runs.values() for m in r["masses"]}, key=float)
    fig, axes = plt.subplots(1, len(masses), figsize=(5.5 * len(masses), 4.2), squeeze=False)
    for ax, mass in zip(axes[0], masses, strict=True):
        for name, r in runs.items():
            curve = r["masses"][mass]["curve"]
            x = [c["vx_cmd"] for c in curve]
            y = [c["vx_mean"] if c["fall_rate"] <= 0.05 else np.nan for c in curve]
            ax.plot(x, y, marker=".", label=name, color="tab:green" if name.startswith("pea") else "tab:gray")
        lim = max(c["vx_cmd"] for r in runs.values() for c in r["masses"][mass]["curve"])
        ax.plot([0, lim], [0, lim], "k:", linewidth=0.8, label="measured = command")
        ax.set_title(f"+{float(mass):g} kg (points with ≤ 5 % falls)")
        ax.set_xlabel("commanded v_x [m/s]")
        ax.set_ylabel("measured v_x [m/s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return save_figure(fig, path)


@stage_main
def main(cfg: DictConfig) -> None:
    """Maximum forward velocity, PEA vs baseline: ``python -m legged_design.stages.velocity``."""
    evaluate_velocity(cfg)


if __name__ == "__main__":
    main()
