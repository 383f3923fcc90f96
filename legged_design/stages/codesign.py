"""Stage ``codesign`` (``make codesign``): three ways to a spring design, compared on the same footing.

Methods (``codesign.methods``), each a design file at ``retrain.design_mass``:

- ``replay``: the paper's replay BO on roll-outs recorded without springs (``design/mass_<m>/theta.json``);
- ``closed_loop``: BO of J measured in closed loop with the design-conditioned policy
  (``design/mass_<m>_closed_loop_conditioned/theta.json``; ``make train-conditioned``, then ``make optimize``
  with ``design.closed_loop.enabled=true design.closed_loop.policy=conditioned``);
- ``codesign_loop``: the co-design loop's design (``codesign_loop/theta.json``, ``make codesign-loop``).

For each method and each held-out seed of ``codesign.eval_seeds`` (seeds no optimisation used) the trained policy
is fine-tuned with the design by the retraining recipe, with the same budget for every method
(``codesign.fine_tune_iterations``, as in each round of the co-design loop), into ``codesign/<method>_s<seed>/``.
On fresh robots it then measures the closed-loop J at the design mass (the optimiser's J from the simulated motor
torque, ``design.closed_loop`` sizes), the payload capacity (``payload``) and the maximum forward velocity at 0 kg
and the design mass (``velocity``); means with Student-t 95 % intervals over
the seeds. With ``codesign.prediction_designs`` > 0, that many designs of the conditioned BO's history are also
fine-tuned (first held-out seed) and their fine-tuned J compared with the conditioned policy's J by rank
(Spearman): how well one conditioned policy predicts what a fine-tuned policy achieves.

Every fine-tune resumes when killed, and each finished measurement is kept beside its policy (``codesign_eval.json``,
reused while the checkpoint, the design and the measuring protocol are unchanged), so a killed comparison loses no
finished work and subsets of methods or seeds can run side by side before one run gathers them.
Writes ``codesign/compare.json`` and ``codesign/compare.png``.
"""

from __future__ import annotations

import contextlib
import copy
import fcntl
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf, open_dict

from legged_design.analysis.closed_loop import closed_loop_check, load_train_config
from legged_design.analysis.stats import paired_log_ratio, seed_summary
from legged_design.config.design import ObjectiveConfig
from legged_design.config.schema import recording_torque_limit
from legged_design.design.params import theta_to_dict
from legged_design.envs.springs import read_theta_file
from legged_design.errors import InputError
from legged_design.paths import RunPaths
from legged_design.rl import resolve_checkpoint
from legged_design.stages.common import set_torch_threads, stage_main, write_json
from legged_design.stages.payload import policy_payload
from legged_design.stages.retrain import variant_config
from legged_design.stages.train import run_training
from legged_design.stages.velocity import velocity_sweep

METHODS = ("replay", "closed_loop", "codesign_loop")


class MissingDesignError(InputError, FileNotFoundError):
    """A method's design file does not exist yet."""


def method_design(paths: RunPaths, method: str, mass: float, seed: int) -> tuple[Path, str]:
    """The design file of a method and the command that makes it."""
    files = {
        "replay": (paths.theta(mass, seed), "make optimize"),
        "closed_loop": (paths.theta(mass, seed, closed_loop=True, policy="conditioned"),
                        "make train-conditioned, then make optimize ARGS=\"design.closed_loop.enabled=true "
                        "design.closed_loop.policy=conditioned\""),
        "codesign_loop": (paths.codesign_loop / "theta.json", "make codesign-loop"),
    }
    if method not in files:
        raise MissingDesignError(f"codesign.methods entry {method!r} is unknown; valid: {', '.join(METHODS)}")
    return files[method]


def _optimisation_cost(paths: RunPaths, method: str, design_file: Path) -> dict[str, Any]:
    """Evaluations and wall time the method's optimisation cost (BO, and the policies it trained)."""
    def bo(history: Path) -> tuple[int, float]:
        recs = [json.loads(line) for line in history.read_text().splitlines() if line.strip()]
        # initial designs have no fit or acquisition time (None)
        times = ("eval_time_s", "fit_time_s", "acq_time_s")
        return len(recs), float(sum(r.get(k) or 0.0 for r in recs for k in times))

    def trained(d: Path) -> float:
        s = d / "summary.json"
        return float(json.loads(s.read_text()).get("wall_time_s", 0.0)) if s.is_file() else 0.0

    if method == "codesign_loop":
        rounds = sorted(paths.codesign_loop.glob("round_*"))
        n, wall = 0, 0.0
        for rd in rounds:
            if (rd / "design" / "history.jsonl").is_file():
                k, w = bo(rd / "design" / "history.jsonl")
                n, wall = n + k, wall + w
        return {"evaluations": n, "wall_s": wall, "training_wall_s": sum(trained(rd / "policy") for rd in rounds),
                "rounds": len(rounds)}
    n, wall = bo(design_file.parent / "history.jsonl")
    training = trained(paths.conditioned) if method == "closed_loop" else 0.0
    return {"evaluations": n, "wall_s": wall, "training_wall_s": training}


def fine_tune(cfg: DictConfig, design_file: Path, seed: int, stage: str) -> Path:
    """Fine-tune the trained policy with a design by the retraining recipe for ``codesign.fine_tune_iterations``;
    returns the run directory."""
    c = copy.deepcopy(cfg)
    with open_dict(c):
        c.retrain.theta_file = str(design_file.resolve())
        c.retrain.fine_tune = True
        c.retrain.max_iterations = int(cfg.codesign.fine_tune_iterations)
    run_training(variant_config(c, "pea", seed), stage=stage)
    return RunPaths.of(cfg).stage_dir(stage)


def _closed_loop_j(cfg: DictConfig, run_dir: Path, theta: np.ndarray, mass: float) -> dict[str, float]:
    cl = cfg.design.closed_loop
    objective: ObjectiveConfig = OmegaConf.to_object(cfg.design.objective)
    part = closed_loop_check(load_train_config(run_dir), resolve_checkpoint("", run_dir, "codesign"),
                             {"design": theta}, objective, mass, robots=int(cl.robots),
                             duration_s=float(cl.duration_s), settle_s=float(cl.settle_s),
                             command=tuple(cfg.rollout.command), torque_limit=recording_torque_limit(cfg),
                             fall_penalty=float(cl.fall_penalty))
    return part["design"]


EVAL_FILE = "codesign_eval.json"


@contextlib.contextmanager
def claimed(lock_file: Path) -> Iterator[bool]:
    """Hold ``lock_file`` while a fine-tune and its measurement run; ``False`` when another run holds it, so that
    comparisons started side by side share the work instead of training the same policy twice."""
    lock_file.parent.mkdir(parents=True, exist_ok=True)
    with lock_file.open("w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _protocol(cfg: DictConfig, parts: tuple[str, ...]) -> dict[str, Any]:
    """The settings a measurement depends on: a kept measurement is reused only while they are unchanged."""
    table = {"closed_loop": cfg.design.closed_loop, "objective": cfg.design.objective, "payload": cfg.payload,
             "velocity": cfg.velocity, "command": cfg.rollout.command, "design_mass": cfg.retrain.design_mass}
    return {k: OmegaConf.to_container(v) if OmegaConf.is_config(v) else v for k, v in table.items() if k in parts}


def kept_measurement(run_dir: Path, theta: np.ndarray, protocol: dict[str, Any],
                     measure: Any) -> dict[str, Any]:
    """``measure()`` for the policy in ``run_dir`` with design ``theta``, or its kept result when one was made of the
    same checkpoint with the same design and protocol."""
    path = run_dir / EVAL_FILE
    key = {"checkpoint": resolve_checkpoint("", run_dir, "codesign").name, "theta": [float(x) for x in theta],
           "protocol": json.loads(json.dumps(protocol))}
    if path.is_file():
        kept = json.loads(path.read_text())
        if {k: kept.get(k) for k in key} == key:
            print(f"[codesign] {run_dir.name}: kept measurement {path}")
            return kept["result"]
    result = measure()
    write_json(path, {**key, "result": result})
    return result


def compare_methods(cfg: DictConfig) -> dict[str, Any]:
    paths = RunPaths.of(cfg)
    cc = cfg.codesign
    set_torch_threads(int(cfg.train.torch_threads))
    mass = float(cfg.retrain.design_mass)
    vc = copy.deepcopy(cfg.velocity)
    with open_dict(vc):
        vc.masses = sorted({0.0, mass})
        vc.envelope_off_masses = []
    out_root = paths.root / "codesign"
    methods: dict[str, Any] = {}
    for method in cc.methods:
        design_file, make = method_design(paths, method, mass, int(cfg.seed))
        if not design_file.is_file():
            raise MissingDesignError(f"codesign method {method!r} needs {design_file}; run {make} first, or "
                                     f"leave it out of codesign.methods")
        theta = read_theta_file(design_file)
        seeds: dict[str, Any] = {}
        for seed in cc.eval_seeds:
            name = f"{method}_s{int(seed)}"
            with claimed(out_root / f"{name}.lock") as mine:
                if not mine:
                    print(f"[codesign] {name}: another run is fine-tuning it; left out here")
                    continue
                print(f"[codesign] {name}: fine-tune with {design_file}")
                d = fine_tune(cfg, design_file, int(seed), f"codesign/{name}")

                def measure(d: Path = d, theta: np.ndarray = theta) -> dict[str, Any]:
                    threads = int(cfg.train.torch_threads)
                    return {"closed_loop": _closed_loop_j(cfg, d, theta, mass),
                            "payload_capacity_kg": policy_payload(d, cfg.payload, threads)["capacity_kg"],
                            "max_velocity": {k: v["max_velocity"] for k, v in
                                             velocity_sweep(d, vc, threads)["masses"].items()}}

                seeds[name] = kept_measurement(d, theta, _protocol(cfg, ("closed_loop", "objective", "payload",
                                                                        "velocity", "command", "design_mass")),
                                               measure)
        if not seeds:
            continue
        methods[method] = {
            "theta": theta_to_dict(theta), "design_file": str(design_file),
            **_optimisation_cost(paths, method, design_file),
            "closed_loop_J": seed_summary([s["closed_loop"]["cost"] for s in seeds.values()]),
            "fall_rate": seed_summary([s["closed_loop"]["fall_rate"] for s in seeds.values()]),
            # J without its fall penalty: what the springs change in the robots that walk
            "walking_J": seed_summary([s["closed_loop"]["cost_walking"] for s in seeds.values()]),
            "payload_capacity_kg": seed_summary([s["payload_capacity_kg"] for s in seeds.values()]),
            "max_velocity": {m: seed_summary([s["max_velocity"][m] for s in seeds.values()]) for m in
                             next(iter(seeds.values()))["max_velocity"]},
            "per_seed": seeds,
        }
    if "replay" in methods:
        for method, m in methods.items():
            if method != "replay":
                m["versus_replay"] = versus_replay(m, methods["replay"], [int(s) for s in cc.eval_seeds])
    result: dict[str, Any] = {"design_mass": mass, "eval_seeds": list(cc.eval_seeds), "methods": methods}
    if int(cc.prediction_designs) > 0:
        result["conditioned_policy_prediction"] = prediction_quality(cfg, mass, int(cc.prediction_designs),
                                                                     int(cc.eval_seeds[0]), out_root)
    result["figure"] = str(plot_compare(result, out_root / "compare.png"))
    write_json(out_root / "compare.json", result)
    for method, m in methods.items():
        j = m["closed_loop_J"]
        print(f"[codesign] {method}: closed-loop J {j['mean']:.3f} ± {j['ci95']:.3f} over {j['seeds']} seeds, "
              f"{m['evaluations']} evaluations, {m['wall_s']:.0f} s of BO")
        if "versus_replay" in m:
            v = m["versus_replay"]["J_ratio_paired"]
            print(f"[codesign] {method} / replay J: {v['ratio']:.3f}, 95 % CI [{v['ratio_ci95'][0]:.3f}, "
                  f"{v['ratio_ci95'][1]:.3f}] ({v['pairs']} paired seeds); 10 % below with the CIs apart: "
                  f"{m['versus_replay']['ten_percent_below_with_cis_apart']}")
            w = m["versus_replay"]["walking_J_ratio_paired"]
            print(f"[codesign] {method} / replay walking J: {w['ratio']:.3f}, 95 % CI [{w['ratio_ci95'][0]:.3f}, "
                  f"{w['ratio_ci95'][1]:.3f}]")
    pred = result.get("conditioned_policy_prediction")
    if pred:
        print(f"[codesign] conditioned policy's J against the fine-tuned J: Spearman {pred['spearman']:.3f} over "
              f"{pred['designs']} designs" + (f" ({len(pred['pending'])} left to another run)" if pred["pending"]
                                               else ""))
    return result


def versus_replay(method: dict[str, Any], replay: dict[str, Any], seeds: list[int]) -> dict[str, Any]:
    """A method's fine-tuned J against the replay design's, seed by seed (the same held-out seed trains both), and
    whether it meets the goal: a mean J at least 10 % below the replay design's with the two 95 % intervals apart."""
    def by_seed(m: dict[str, Any], key: str) -> list[float | None]:
        js = {name.rsplit("_s", 1)[1]: v["closed_loop"].get(key) for name, v in m["per_seed"].items()}
        return [js.get(str(s)) for s in seeds]

    j, r = method["closed_loop_J"], replay["closed_loop_J"]
    apart = bool(np.isfinite(j["ci95"]) and np.isfinite(r["ci95"]) and j["mean"] + j["ci95"] < r["mean"] - r["ci95"])
    return {"J_ratio_paired": paired_log_ratio(by_seed(method, "cost"), by_seed(replay, "cost")),
            # the same without the fall penalty: the springs' effect on the robots that walk
            "walking_J_ratio_paired": paired_log_ratio(by_seed(method, "cost_walking"),
                                                       by_seed(replay, "cost_walking")),
            "ten_percent_below_with_cis_apart": bool(j["mean"] <= 0.9 * r["mean"] and apart)}


def prediction_picks(costs: list[float], count: int) -> list[int]:
    """Indices of ``count`` designs at evenly spaced ranks of ``costs``, best first and worst last."""
    ranks = np.unique(np.round(np.linspace(0, len(costs) - 1, min(count, len(costs)))).astype(int))
    return [int(i) for i in np.argsort(np.asarray(costs), kind="stable")[ranks]]


def prediction_quality(cfg: DictConfig, mass: float, count: int, seed: int, out_root: Path) -> dict[str, Any]:
    """Spearman rank correlation of the conditioned policy's J and the fine-tuned J over ``count`` designs of the
    conditioned closed-loop BO's history, taken at evenly spaced ranks of the conditioned J (its best and worst
    included): the Latin-hypercube points alone are mostly designs on which every robot falls, whose order says
    nothing about the designs BO picks from."""
    from scipy.stats import spearmanr

    paths = RunPaths.of(cfg)
    history = paths.design_run(mass, int(cfg.seed), closed_loop=True, policy="conditioned") / "history.jsonl"
    if not history.is_file():
        raise MissingDesignError(f"codesign.prediction_designs needs the conditioned closed-loop BO history "
                                 f"{history}; run it first or set codesign.prediction_designs=0")
    history_recs = [json.loads(line) for line in history.read_text().splitlines() if line.strip()]
    rows, pending = [], []
    for i in prediction_picks([float(r["cost"]) for r in history_recs], count):  # named by the history index
        rec = history_recs[i]
        with claimed(out_root / "prediction" / f"design_{i}.lock") as mine:
            if not mine:
                print(f"[codesign] prediction design {i}: another run is fine-tuning it; left out here")
                pending.append(i)
                continue
            design_file = out_root / "prediction" / f"design_{i}.json"
            theta = np.asarray(rec["theta"], dtype=np.float64)
            design_file.write_text(json.dumps(theta_to_dict(theta), indent=2))
            d = fine_tune(cfg, design_file, seed, f"codesign/prediction/design_{i}")
            part = kept_measurement(d, theta, _protocol(cfg, ("closed_loop", "objective", "command", "design_mass")),
                                    lambda d=d, theta=theta: _closed_loop_j(cfg, d, theta, mass))
        rows.append({"history_index": i, "theta": theta.tolist(), "conditioned_J": float(rec["cost"]),
                     "fine_tuned_J": float(part["cost"]), "fine_tuned_fall_rate": float(part["fall_rate"])})
    rho = spearmanr([r["conditioned_J"] for r in rows], [r["fine_tuned_J"] for r in rows]).statistic \
        if len(rows) >= 3 else float("nan")
    return {"spearman": float(rho), "designs": len(rows), "rows": rows, "pending": pending}


def plot_compare(result: dict[str, Any], path: Path) -> Path:
    """Per method: closed-loop J with and without its fall penalty, payload capacity and maximum velocity after
    fine-tuning (mean ± 95 % CI, seeds as dots); and the conditioned policy's predictions against the fine-tuned J."""
    from legged_design.analysis.plots import plt, save_figure  # sets the headless backend first

    pred = result.get("conditioned_policy_prediction")
    methods = result["methods"]
    panels: list[tuple[str, list[dict[str, Any]]]] = [
        ("closed-loop J after fine-tuning", [m["closed_loop_J"] for m in methods.values()]),
        ("walking J (no fall penalty)", [m["walking_J"] for m in methods.values()]),
        ("payload capacity [kg]", [m["payload_capacity_kg"] for m in methods.values()]),
    ]
    if methods:
        for mass in next(iter(methods.values()))["max_velocity"]:
            panels.append((f"max. velocity at +{float(mass):g} kg [m/s]",
                           [m["max_velocity"][mass] for m in methods.values()]))
    n = len(panels) + (1 if pred else 0)
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.8), squeeze=False)
    for ax, (label, stats) in zip(axes[0], panels, strict=False):
        for i, st in enumerate(stats):
            seeds = [np.nan if v is None else v for v in st["per_seed"]]
            ax.bar(i, np.nan_to_num(st["mean"]), yerr=np.nan_to_num(st["ci95"]), color=f"C{i}", alpha=0.55,
                   capsize=4)
            ax.plot([i] * len(seeds), seeds, "k.")
        ax.set_xticks(range(len(methods)), list(methods), fontsize=8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].set_title(f"+{result['design_mass']:g} kg, held-out seeds {result['eval_seeds']}", fontsize=9)
    if pred:
        ax = axes[0][-1]
        ax.plot([r["conditioned_J"] for r in pred["rows"]], [r["fine_tuned_J"] for r in pred["rows"]], "o")
        ax.set_xlabel("J with the conditioned policy")
        ax.set_ylabel("J after fine-tuning with the design")
        ax.set_title(f"prediction: Spearman {pred['spearman']:.2f} over {pred['designs']} designs", fontsize=9)
        ax.grid(alpha=0.3)
    return save_figure(fig, path)


@stage_main
def main(cfg: DictConfig) -> None:
    """Compare replay BO, closed-loop BO on the conditioned policy and the co-design loop:
    ``python -m legged_design.stages.codesign``."""
    compare_methods(cfg)


if __name__ == "__main__":
    main()
