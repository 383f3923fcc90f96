"""Stage ``rollout``: record the trained policy at each added base mass.

For every mass in ``rollout.masses``, ``rollout.num_envs`` robots walk with ``rollout.command`` for
``rollout.duration_s`` after ``rollout.settle_s``, with the motor limit the policy was trained with (or
``rollout.torque_limit``, e.g. relaxed to 10 N·m to record what the policy asks for); the fraction of samples at
or above the real limit is reported.

With ``rollout.fine_tune_iterations`` > 0 each mass gets its own policy, fine-tuned at that fixed mass from the
next lighter mass's policy (``rollouts/policy_mass_<m>/``); with selection on, a fine-tune none of whose
checkpoints walks within ``selection.max_fall_rate`` trains on, up to ``rollout.fine_tune_rounds`` rounds.
With ``rollout.spring_continuation`` as well, every mass after the lightest positive one is fine-tuned and recorded
**with the spring designed for the next lighter mass** (its replay BO runs here first): in the crouched gait a
policy learns, the motors alone cannot hold single support much beyond +1 kg (``make statics``), so without a
spring there is no walking gait at the heavy masses to design on. Such a file stores the joint torque, motor
plus spring (``tau``), and the spring's share (``tau_spring``); the replay objective swaps that spring for each
candidate, as in the co-design loop.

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
from legged_design.analysis.selection import select_checkpoint
from legged_design.config.design import DesignConfig
from legged_design.config.schema import recording_torque_limit
from legged_design.design.rollout_file import RolloutFormatError, load_rollout, read_sidecar, save_rollout
from legged_design.envs.legged_env import LeggedEnv
from legged_design.errors import ConfigError, InputError
from legged_design.paths import RunPaths
from legged_design.rl import SELECTION_FILE, load_policy, resolve_checkpoint
from legged_design.stages.common import seed_everything, set_torch_threads, stage_main, write_json


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def rollout_arrays(run: PolicyRun, joint_names: tuple[str, ...], substep: bool, torque_limit: float,
                   motor_limit: float, with_spring: bool = False) -> dict[str, Any]:
    """Turn a :class:`PolicyRun` (recorded per substep) into the roll-out file's arrays, (robots, samples, …).

    At the policy rate (``substep=False``) a sample is one policy step: q and qd at its start and the torque
    averaged over its substeps (energy integrals then only approximate the exact substep sums). With
    ``with_spring`` the robot walked with a parallel spring: ``tau`` is the joint torque, motor plus spring, and
    ``tau_spring`` the spring's share (the replay objective swaps that spring for each candidate).
    """
    s = run.substeps
    repeat = s["q"].shape[0] // run.alive.shape[0]
    q, qd, tau, dt = s["q"], s["qd"], s["tau"], float(s["dt_substep"])
    spring = s["tau_spring"] if with_spring else None
    if with_spring:
        tau = tau + spring
    if not substep:
        q, qd = q[::repeat], qd[::repeat]
        tau = tau.reshape(-1, repeat, *tau.shape[1:]).mean(axis=1)
        if spring is not None:
            spring = spring.reshape(-1, repeat, *spring.shape[1:]).mean(axis=1)
        dt, repeat = dt * repeat, 1

    def per_sample(x: np.ndarray) -> np.ndarray:
        return np.repeat(x, repeat, axis=0)

    valid = per_sample(run.alive)
    swap = lambda x: np.swapaxes(x, 0, 1)  # noqa: E731 - (T, N, …) -> (N, T, …)
    arrays = {
        "q": swap(q), "qd": swap(qd), "tau": swap(tau), "dt": dt,
        "joint_names": np.asarray(joint_names), "added_mass": float(run.added_mass[0]),
        "valid": swap(valid), "fell": run.fell,
        "base_lin_vel": swap(per_sample(run.base_lin_vel)), "base_ang_vel": swap(per_sample(run.base_ang_vel)),
        "torque_limit_recorded": torque_limit, "motor_torque_limit": motor_limit,
    }
    if spring is not None:
        arrays["tau_spring"] = swap(spring)
    return arrays


def fixed_mass_fine_tune_config(cfg: DictConfig, mass: float, init: Path, iterations: int,
                                design_file: Path | None = None, purpose: str = "a spring-continued roll-out"
                                ) -> DictConfig:
    """The training configuration that fine-tunes ``init`` for ``iterations`` at the fixed added ``mass``, with
    the spring of ``design_file`` (control type S on the configured motor law) when given."""
    from legged_design.analysis.closed_loop import spring_config

    c = spring_config(cfg, purpose, design_file) if design_file is not None else copy.deepcopy(cfg)
    with open_dict(c):
        c.env.domain_rand.added_mass_range = [mass, mass]
        c.env.domain_rand.added_mass_curriculum = False
        c.train.max_iterations = int(iterations)
        c.train.init_checkpoint = str(Path(init).resolve())
        if c.selection.enabled:  # checkpoints spaced so that the selection has its candidates within the run
            c.train.save_interval = max(1, int(iterations) // max(1, int(c.selection.max_candidates)))
            c.selection.commands = list(cfg.rollout.selection_commands)
    return c


def _trained_spring(policy_dir: Path) -> str:
    """The spring design file a training directory was trained with ('' for none)."""
    saved = OmegaConf.load(policy_dir / "config.yaml")
    return str(saved.control.spring.theta_file) if str(saved.control.type) == "S" else ""


def mass_policy(cfg: DictConfig, mass: float, init: Path, spring: Path | None) -> Path:
    """The checkpoint of the policy fine-tuned at ``mass`` from ``init`` (with the spring of ``spring``), trained
    here when missing or unfinished (:func:`~legged_design.stages.train.run_training` resumes). With selection on,
    a round whose checkpoints all fall above the bound is followed by another, up to ``rollout.fine_tune_rounds``."""
    from legged_design.stages.train import run_training

    paths, rc = RunPaths.of(cfg), cfg.rollout
    d = paths.mass_policy(mass)
    want = str(Path(spring).resolve()) if spring is not None else ""
    if (d / "config.yaml").is_file() and _trained_spring(d) != want:
        raise InputError(f"{d} was fine-tuned with spring {_trained_spring(d) or 'none'!r}, this roll-out asks "
                         f"for {want or 'none'!r} (rollout.spring_continuation); delete {d} to fine-tune again")
    if int(rc.fine_tune_rounds) < 1:
        raise ConfigError(f"rollout.fine_tune_rounds={rc.fine_tune_rounds}: set it to 1 or more")
    per_round = int(rc.fine_tune_iterations)
    rounds = int(rc.fine_tune_rounds) if cfg.selection.enabled else 1
    stage = str(d.relative_to(paths.root))
    summary = d / "summary.json"
    c = fixed_mass_fine_tune_config(cfg, mass, init, per_round, spring)
    for r in range(1, rounds + 1):
        with open_dict(c):
            c.train.max_iterations = r * per_round  # a later round resumes the same run for one round more
            c.selection.max_candidates = r * int(cfg.selection.max_candidates)  # every round's checkpoints
        done = summary.is_file() and json.loads(summary.read_text())["iterations"] >= r * per_round
        if not done:  # (re)enter the fine-tuning; run_training resumes from its checkpoints (and selects one)
            with_what = f" with the spring of {spring}" if spring is not None else ""
            more = f", round {r} of up to {rounds}" if r > 1 else ""
            print(f"[rollout] policy for +{mass:g} kg: fine-tuned from {init}{with_what}{more} -> {d}")
            run_training(c, stage=stage)
        elif c.selection.enabled:
            select_checkpoint(c, d, stage)
        if r == rounds or _selection_meets(d):  # without selection there is one round
            break
        bound = 100 * float(cfg.selection.max_fall_rate)
        print(f"[rollout] +{mass:g} kg: no checkpoint of round {r} walks within {bound:g} % falls; training on "
              f"(rollout.fine_tune_rounds={rounds})")
    return resolve_checkpoint("", d, "rollout")


def _selection_meets(policy_dir: Path) -> bool:
    """Whether the kept selection of ``policy_dir`` found a checkpoint that meets its fall bound."""
    path = policy_dir / SELECTION_FILE
    return path.is_file() and bool(json.loads(path.read_text()).get("meets_rule", False))


def design_for_continuation(cfg: DictConfig, mass: float) -> Path:
    """The replay design at ``mass`` (``design/mass_<m>/theta.json``), optimised on its roll-out first; the BO
    resumes from its history, so a finished one returns at once and the optimize stage later skips it."""
    from legged_design.stages.optimize import optimize_rollout

    paths = RunPaths.of(cfg)
    design: DesignConfig = OmegaConf.to_object(cfg.design)
    design.bo.seed = int(cfg.seed)
    design.added_mass = float(mass)
    print(f"[rollout] spring continuation: the +{mass:g} kg design before the next mass")
    # the cost maps are left to the optimize stage, which resumes this BO and draws them once
    optimize_rollout(paths.rollout(mass), design, paths.design_run(mass, int(cfg.seed)), cost_maps=False)
    return paths.theta(mass, int(cfg.seed))


def record_policy(env: LeggedEnv, train_cfg: DictConfig, checkpoint: Path, mass: float, rc: Any, limit: float,
                  with_spring: bool = False) -> tuple[dict[str, Any], dict[str, Any]]:
    """Roll out ``checkpoint`` (trained by ``train_cfg``) in ``env`` at ``mass`` with the ``rollout`` settings
    ``rc``: the roll-out arrays (with ``with_spring``, ``tau`` is the joint torque, motor + spring) and the
    tracking summary."""
    _, policy = load_policy(env, train_cfg.train, checkpoint)
    run = run_policy(env, policy, list(rc.command), mass, float(rc.duration_s), float(rc.settle_s),
                     record_substeps=True)
    arrays = rollout_arrays(run, env.robot.joint_names, bool(rc.record_every_substep), limit,
                            float(train_cfg.control.torque_limit), with_spring=with_spring)
    return arrays, tracking_summary(run, limit)


def record_with_spring(cfg: DictConfig, train_cfg: DictConfig, checkpoint: Path,
                       mass: float) -> tuple[dict[str, Any], dict[str, Any]]:
    """:func:`record_policy` for a policy trained with its spring (control type S, ``train_cfg``), in an
    environment of its own."""
    rc = cfg.rollout
    limit = recording_torque_limit(cfg)
    env = LeggedEnv(eval_config(train_cfg, int(rc.num_envs), rc.duration_s + rc.settle_s, torque_limit=limit))
    return record_policy(env, train_cfg, checkpoint, mass, rc, limit, with_spring=True)


def rollout_meta(cfg: DictConfig, checkpoint: Path, mass: float, tracking: dict[str, Any],
                 spring: Path | None, digest: str | None = None) -> dict[str, Any]:
    """The provenance sidecar of a roll-out file: checkpoint and its hash (``digest`` when already computed),
    seed, command, tracking, the spring."""
    meta = {"checkpoint": str(checkpoint), "checkpoint_sha256": digest or file_sha256(checkpoint),
            "seed": int(cfg.seed),
            "command": list(cfg.rollout.command), "added_mass": float(mass), "tracking": tracking}
    if spring is not None:
        meta.update({"tau": f"joint torque: motor + the spring of {spring}", "spring_design": str(spring)})
    return meta


def record_rollouts(cfg: DictConfig) -> dict[str, Any]:
    """Record every mass of ``rollout.masses`` in increasing order (see the module docstring)."""
    paths = RunPaths.of(cfg)
    rc = cfg.rollout
    seed_everything(int(cfg.seed))
    set_torch_threads(int(cfg.train.torch_threads))
    fine_tune = int(rc.fine_tune_iterations) > 0
    if rc.spring_continuation and not fine_tune:
        raise ConfigError("rollout.spring_continuation=true fine-tunes each mass with the lighter mass's spring; "
                          "set rollout.fine_tune_iterations > 0 (e.g. 100) or rollout.spring_continuation=false")
    motor_limit = float(cfg.control.torque_limit)
    limit = recording_torque_limit(cfg)
    env: LeggedEnv | None = None  # the no-spring recording environment, built when first needed
    summary: dict[str, Any] = {"masses": {}, "policy_per_mass": fine_tune,
                               "spring_continuation": bool(rc.spring_continuation)}
    previous = resolve_checkpoint(str(rc.checkpoint), paths.train, "train")
    lighter: float | None = None  # the last positive mass recorded
    for mass in sorted({float(m) for m in rc.masses}):
        spring = design_for_continuation(cfg, lighter) if rc.spring_continuation and lighter is not None else None
        checkpoint = mass_policy(cfg, mass, previous, spring) if fine_tune and mass > 0.0 else previous
        previous = checkpoint
        if mass > 0.0:
            lighter = mass
        digest = file_sha256(checkpoint)
        summary.setdefault("checkpoint", str(checkpoint))
        path = paths.rollout(mass)
        sidecar = read_sidecar(path) if path.is_file() else None
        if sidecar is not None and sidecar.get("checkpoint_sha256") == digest:
            try:
                rollout = load_rollout(path)
                m = summary["masses"][str(mass)] = _mass_summary(rollout.motor_tau, rollout.valid, rollout.fell,
                                                                 motor_limit, sidecar.get("tracking", {}))
                m["checkpoint"], m["forced"] = str(checkpoint), sidecar.get("forced", False)
                m["spring_design"] = sidecar.get("spring_design")
                print(f"[rollout] +{mass:g} kg: {path} exists, skipped")
                continue
            except RolloutFormatError:
                pass
        if spring is None:
            if env is None:  # one no-spring environment serves every mass
                env = LeggedEnv(eval_config(cfg, rc.num_envs, rc.duration_s + rc.settle_s, torque_limit=limit))
            arrays, tracking = record_policy(env, cfg, checkpoint, float(mass), rc, limit)
        else:
            train_cfg = OmegaConf.load(paths.mass_policy(mass) / "config.yaml")
            arrays, tracking = record_with_spring(cfg, train_cfg, checkpoint, mass)
        forced = check_fall_rate(float(np.mean(arrays["fell"])), float(mass), checkpoint, rc)
        meta = {**rollout_meta(cfg, checkpoint, mass, tracking, spring, digest), "forced": forced,
                "config": OmegaConf.to_container(cfg, resolve=True)}
        save_rollout(path, arrays, meta)
        motor = arrays["tau"] - arrays.get("tau_spring", 0.0)
        m = summary["masses"][str(mass)] = _mass_summary(motor, arrays["valid"], arrays["fell"], motor_limit,
                                                         tracking)
        m["checkpoint"], m["forced"] = str(checkpoint), forced
        m["spring_design"] = str(spring) if spring is not None else None
        with_what = f" (spring of {spring})" if spring is not None else ""
        print(f"[rollout] +{mass:g} kg{with_what}: vx {tracking['vx_mean']:.3f} m/s, falls "
              f"{100 * m['fall_rate']:.0f} %, motor |tau| at the {motor_limit} N·m limit in "
              f"{100 * m['fraction_at_motor_limit']:.2f} % of samples -> {path}")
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
            data = r.motor_tau[..., j][r.valid]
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
