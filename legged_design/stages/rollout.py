"""Stage ``rollout``: record the trained policy (no springs) at each added base mass.

For every mass in ``rollout.masses``, ``rollout.num_envs`` robots walk with ``rollout.command`` for
``rollout.duration_s`` after ``rollout.settle_s``, with the motor limit the policy was trained with (or
``rollout.torque_limit``, e.g. relaxed to 10 N·m to record what the policy asks for); the fraction of samples at
or above the real limit is reported.

Writes ``<run_dir>/rollouts/mass_<m>.npz`` (format: :mod:`legged_design.design.rollout_file`) with a JSON
sidecar (checkpoint, its SHA-256, configuration, seed), ``summary.json`` and ``torque_distributions.png``.
Masses whose file already exists and validates are skipped, so a killed stage resumes.
"""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf, open_dict

from legged_design.analysis.evaluation import PolicyRun, eval_config, run_policy, tracking_summary
from legged_design.config.schema import recording_torque_limit
from legged_design.design.rollout_file import RolloutFormatError, load_rollout, read_sidecar, save_rollout
from legged_design.envs.legged_env import LeggedEnv
from legged_design.errors import InputError
from legged_design.paths import RunPaths
from legged_design.rl import load_policy, resolve_checkpoint
from legged_design.stages.common import seed_everything, set_torch_threads, stage_main, write_json


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def rollout_arrays(run: PolicyRun, joint_names: tuple[str, ...], substep: bool, torque_limit: float,
                   motor_limit: float) -> dict[str, Any]:
    """Turn a :class:`PolicyRun` (recorded per substep) into the roll-out file's arrays, (robots, samples, …).

    At the policy rate (``substep=False``) a sample is one policy step: q and qd at its start and the motor
    torque averaged over its substeps (energy integrals then only approximate the exact substep sums).
    """
    s = run.substeps
    repeat = s["q"].shape[0] // run.alive.shape[0]
    q, qd, tau, dt = s["q"], s["qd"], s["tau"], float(s["dt_substep"])
    if not substep:
        q, qd = q[::repeat], qd[::repeat]
        tau = tau.reshape(-1, repeat, *tau.shape[1:]).mean(axis=1)
        dt, repeat = dt * repeat, 1

    def per_sample(x: np.ndarray) -> np.ndarray:
        return np.repeat(x, repeat, axis=0)

    valid = per_sample(run.alive)
    swap = lambda x: np.swapaxes(x, 0, 1)  # noqa: E731 - (T, N, …) -> (N, T, …)
    return {
        "q": swap(q), "qd": swap(qd), "tau": swap(tau), "dt": dt,
        "joint_names": np.asarray(joint_names), "added_mass": float(run.added_mass[0]),
        "valid": swap(valid), "fell": run.fell,
        "base_lin_vel": swap(per_sample(run.base_lin_vel)), "base_ang_vel": swap(per_sample(run.base_ang_vel)),
        "torque_limit_recorded": torque_limit, "motor_torque_limit": motor_limit,
    }


def policies_per_mass(cfg: DictConfig) -> dict[float, Path]:
    """The checkpoint that walks at each mass of ``rollout.masses``: the trained policy, or with
    ``rollout.fine_tune_iterations`` > 0 one fine-tuned at that fixed mass (trained here if missing). Masses are
    fine-tuned in increasing order, each from the policy of the next lighter mass: a curriculum over the masses."""
    paths, rc = RunPaths.of(cfg), cfg.rollout
    base = resolve_checkpoint(str(rc.checkpoint), paths.train, "train")
    masses = sorted({float(m) for m in rc.masses})
    if int(rc.fine_tune_iterations) <= 0:
        return dict.fromkeys(masses, base)
    from legged_design.stages.train import run_training

    policies, previous = {}, base
    for m in masses:
        if m <= 0.0:
            policies[m] = base
            continue
        d = paths.mass_policy(m)
        summary = d / "summary.json"
        done = summary.is_file() and json.loads(summary.read_text())["iterations"] >= int(rc.fine_tune_iterations)
        if not done:  # (re)enter the fine-tuning; run_training resumes from its checkpoints
            c = copy.deepcopy(cfg)
            with open_dict(c):
                c.env.domain_rand.added_mass_range = [m, m]
                c.env.domain_rand.added_mass_curriculum = False
                c.train.max_iterations = int(rc.fine_tune_iterations)
                c.train.init_checkpoint = str(previous)
            print(f"[rollout] policy for +{m:g} kg: fine-tuned from {previous} -> {d}")
            run_training(c, stage=str(d.relative_to(paths.root)))
        previous = policies[m] = resolve_checkpoint("", d, "rollout")
    return policies


def record_rollouts(cfg: DictConfig) -> dict[str, Any]:
    paths = RunPaths.of(cfg)
    rc = cfg.rollout
    seed_everything(int(cfg.seed))
    set_torch_threads(int(cfg.train.torch_threads))
    motor_limit = float(cfg.control.torque_limit)
    limit = recording_torque_limit(cfg)
    env = LeggedEnv(eval_config(cfg, rc.num_envs, rc.duration_s + rc.settle_s, torque_limit=limit))
    summary: dict[str, Any] = {"masses": {}, "policy_per_mass": int(rc.fine_tune_iterations) > 0}
    policies = policies_per_mass(cfg)
    for mass in rc.masses:
        checkpoint = policies[float(mass)]
        digest = file_sha256(checkpoint)
        summary.setdefault("checkpoint", str(checkpoint))
        path = paths.rollout(float(mass))
        if path.is_file() and (read_sidecar(path) or {}).get("checkpoint_sha256") == digest:
            try:
                rollout = load_rollout(path)
                summary["masses"][str(mass)] = _mass_summary(rollout.tau, rollout.valid, rollout.fell, motor_limit,
                                                             (read_sidecar(path) or {}).get("tracking", {}))
                summary["masses"][str(mass)]["checkpoint"] = str(checkpoint)
                print(f"[rollout] +{mass:g} kg: {path} exists, skipped")
                continue
            except RolloutFormatError:
                pass
        _, policy = load_policy(env, cfg.train, checkpoint)
        run = run_policy(env, policy, list(rc.command), float(mass), float(rc.duration_s), float(rc.settle_s),
                         record_substeps=True)
        arrays = rollout_arrays(run, env.robot.joint_names, bool(rc.record_every_substep), limit,
                                motor_limit)
        tracking = tracking_summary(run, limit)
        forced = check_fall_rate(float(np.mean(run.fell)), float(mass), checkpoint, rc)
        meta = {
            "checkpoint": str(checkpoint), "checkpoint_sha256": digest, "seed": int(cfg.seed),
            "command": list(rc.command), "added_mass": float(mass), "tracking": tracking, "forced": forced,
            "config": OmegaConf.to_container(cfg, resolve=True),
        }
        save_rollout(path, arrays, meta)
        summary["masses"][str(mass)] = _mass_summary(arrays["tau"], arrays["valid"], arrays["fell"], motor_limit,
                                                     tracking)
        m = summary["masses"][str(mass)]
        m["checkpoint"], m["forced"] = str(checkpoint), forced
        print(f"[rollout] +{mass:g} kg: vx {tracking['vx_mean']:.3f} m/s, falls {100 * m['fall_rate']:.0f} %, "
              f"|tau| at the {motor_limit} N·m limit in {100 * m['fraction_at_motor_limit']:.2f} % of samples "
              f"-> {path}")
    figure = plot_torque_distributions(paths, [float(m) for m in rc.masses], motor_limit)
    summary["figure"] = str(figure)
    write_json(paths.rollouts / "summary.json", summary)
    return summary


class FallingPolicyError(InputError, ValueError):
    """A policy falls too often at a mass for its roll-out to design springs on."""


def check_fall_rate(fall_rate: float, mass: float, checkpoint: Path, rc: Any) -> bool:
    """Refuse a roll-out above ``rollout.max_fall_rate`` unless ``rollout.force``; True when forced through."""
    if fall_rate <= float(rc.max_fall_rate):
        return False
    what = (f"the policy {checkpoint} fell in {100 * fall_rate:.0f} % of the roll-out runs at +{mass:g} kg "
            f"(rollout.max_fall_rate = {100 * float(rc.max_fall_rate):g} %)")
    if not rc.force:
        raise FallingPolicyError(f"{what}; train a policy that carries this mass (more rollout.fine_tune_iterations "
                                 "or a payload curriculum), or set rollout.force=true to record it anyway")
    print(f"[rollout] warning: {what}; recorded because rollout.force=true")
    return True


def _mass_summary(tau: np.ndarray, valid: np.ndarray, fell: np.ndarray, motor_limit: float,
                  tracking: dict) -> dict[str, Any]:
    t = np.abs(tau[valid])
    return {
        "fall_rate": float(np.mean(fell)),
        "fraction_at_motor_limit": float(np.mean(t >= motor_limit - 1e-6)) if t.size else float("nan"),
        "torque_abs_p99_per_joint": np.quantile(np.abs(np.where(valid[..., None], tau, 0.0)), 0.99,
                                                axis=(0, 1)).tolist(),
        "torque_abs_max": float(t.max()) if t.size else float("nan"),
        "vx_mean": tracking.get("vx_mean"),
    }


def plot_torque_distributions(paths: RunPaths, masses: list[float], motor_limit: float) -> Path:
    """Violin plots of the demanded torque per joint (columns) and added mass (colours)."""
    from legged_design.analysis.plots import JOINT_LABELS, plt, save_figure  # headless backend first

    fig, axes = plt.subplots(1, 6, figsize=(15, 3.8), sharey=True)
    colors = plt.cm.viridis(np.linspace(0.1, 0.9, len(masses)))
    for k, mass in enumerate(masses):
        path = paths.rollout(mass)
        if not path.is_file():
            continue
        r = load_rollout(path)
        for j, ax in enumerate(axes):
            data = r.tau[..., j][r.valid]
            if data.size > 20000:
                data = data[:: data.size // 20000]
            parts = ax.violinplot([data], positions=[k], showextrema=False, widths=0.8)
            for body in parts["bodies"]:
                body.set_facecolor(colors[k])
                body.set_alpha(0.8)
    for j, ax in enumerate(axes):
        ax.set_title(JOINT_LABELS[j], fontsize=9)
        ax.set_xticks(range(len(masses)), [f"+{m:g}" for m in masses])
        ax.set_xlabel("added mass [kg]")
        for s in (-1, 1):
            ax.axhline(s * motor_limit, color="k", linestyle=":", linewidth=0.8)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("motor torque τ [N·m]")
    fig.suptitle("Recorded motor torque per joint (dotted: the motors' 2.7 N·m limit)")
    return save_figure(fig, paths.rollouts / "torque_distributions.png")


@stage_main
def main(cfg: DictConfig) -> None:
    """Record roll-outs at each added mass: ``python -m legged_design.stages.rollout [overrides]``."""
    record_rollouts(cfg)


if __name__ == "__main__":
    main()
