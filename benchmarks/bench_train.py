"""Training throughput: env steps per second of collection and of whole PPO iterations, against raw physics.

For each simulation backend (``--backend``) and robot count (``--num-envs``) it builds the quick preset's
environment and rsl_rl runner (``legged_design.rl.runner_config``, the configuration ``make train`` uses), trains
``--warmup`` iterations untimed and ``--iterations`` timed ones, and reads rsl_rl's own collection and learning
times of each iteration. Then it times the raw batched physics of the same batch from its state after training
(:func:`legged_design.sim.throughput.raw_physics_rate`). A row holds:

- ``collection_env_steps_per_s``: robots × steps per env / collection time (policy inference + env steps);
- ``iteration_env_steps_per_s``: the same over collection + learning (returns and the PPO update);
- ``learner_share``: learning time / iteration time;
- ``raw_physics_steps_per_s`` and ``raw_limit_env_steps_per_s`` (raw / substeps per policy step): the most env
  steps per second the physics alone allows;
- ``iteration_over_raw``: iteration env steps/s over that limit (1.0: training costs nothing beyond physics);
- with ``--profile K``: ``profile``, K more iterations under :mod:`cProfile` (after the timed ones, which stay
  unprofiled), their collection and learning each split into physics, network forward, backward and other
  (:mod:`legged_design.sim.time_shares`), with the functions that took longest.

Rows are appended to ``runs/bench/train.json`` with ``--label`` (e.g. before / after a change), the commit and the
torch thread count, so that a before / after pair sits in one file. Figures are medians over the timed
iterations. Example::

    python benchmarks/bench_train.py --num-envs 1024 --iterations 5 --label after
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import time
from pathlib import Path
from typing import Any

import torch
from hydra import compose, initialize_config_dir
from rsl_rl.runners import OnPolicyRunner

from legged_design.config import CONF_DIR
from legged_design.envs.legged_env import LeggedEnv
from legged_design.rl import runner_config, runner_device
from legged_design.runtime import seed_everything, set_torch_threads
from legged_design.sim import BACKENDS
from legged_design.sim.throughput import raw_physics_rate
from legged_design.sim.time_shares import PhaseProfiler
from legged_design.sim.warp_sim import warp_available


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def profile_iterations(runner: OnPolicyRunner, iterations: int) -> dict[str, Any]:
    """Where ``iterations`` more PPO iterations of ``runner`` spend their time, collection and learning apart."""
    profiler = PhaseProfiler()
    update = runner.alg.update
    runner.alg.update = profiler.wrap(update)  # type: ignore[method-assign]
    try:
        profiler.start()
        runner.learn(num_learning_iterations=iterations, init_at_random_ep_len=False)
    finally:
        profiler.stop()
        runner.alg.update = update  # type: ignore[method-assign]
    return {"iterations": iterations, **profiler.shares()}


def bench(num_envs: int, backend: str, device: str, iterations: int, warmup: int, raw_seconds: float,
          overrides: list[str], profile: int = 0) -> dict[str, Any]:
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[f"env.num_envs={num_envs}", f"sim.backend={backend}",
                                           f"sim.device={device}", *overrides])
    seed_everything(int(cfg.seed))
    set_torch_threads(int(cfg.train.torch_threads))
    env = LeggedEnv(cfg)
    runner = OnPolicyRunner(env, runner_config(cfg.train), log_dir=None, device=runner_device(cfg.train, env))
    times: list[tuple[float, float]] = []
    log = runner.logger.log

    def timed_log(**kwargs: Any) -> None:
        times.append((float(kwargs["collect_time"]), float(kwargs["learn_time"])))
        log(**kwargs)

    runner.logger.log = timed_log  # type: ignore[method-assign]
    start = time.perf_counter()
    runner.learn(num_learning_iterations=warmup + iterations, init_at_random_ep_len=True)
    wall = time.perf_counter() - start
    timed = times[warmup:]
    collect = statistics.median(c for c, _ in timed)
    learn = statistics.median(u for _, u in timed)
    steps = num_envs * int(cfg.train.num_steps_per_env)
    profiled = profile_iterations(runner, profile) if profile > 0 else None
    raw = raw_physics_rate(env.sim, env.decimation, raw_seconds)
    limit = raw / env.decimation
    return {
        "backend": backend, "device": env.sim.device, "num_envs": num_envs,
        "torch_threads": torch.get_num_threads(), "steps_per_env": int(cfg.train.num_steps_per_env),
        "iterations_timed": len(timed), "collection_s": collect, "learning_s": learn,
        "iteration_s": collect + learn, "wall_s": wall,
        "collection_env_steps_per_s": steps / collect, "iteration_env_steps_per_s": steps / (collect + learn),
        "learner_share": learn / (collect + learn), "raw_physics_steps_per_s": raw,
        "raw_limit_env_steps_per_s": limit, "collection_over_raw": steps / collect / limit,
        "iteration_over_raw": steps / (collect + learn) / limit,
        **({"profile": profiled} if profiled is not None else {}),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1024])
    parser.add_argument("--backend", nargs="+", default=["mujoco_batch"], choices=BACKENDS)
    parser.add_argument("--device", default="cpu", help="warp device of the warp rows (cpu, cuda:0)")
    parser.add_argument("--iterations", type=int, default=5, help="timed PPO iterations per row")
    parser.add_argument("--warmup", type=int, default=2, help="untimed PPO iterations before them")
    parser.add_argument("--raw-seconds", type=float, default=5.0, help="timing window of the raw physics")
    parser.add_argument("--label", default="", help="names the rows (e.g. before, after)")
    parser.add_argument("--override", nargs="*", default=[], help="extra Hydra overrides, e.g. train.torch_threads=1")
    parser.add_argument("--profile", type=int, default=0, metavar="K",
                        help="profile K more iterations after the timed ones (0: none)")
    parser.add_argument("--out", type=Path, default=Path("runs/bench/train.json"))
    args = parser.parse_args()
    backends = list(args.backend)
    if "warp" in backends and (reason := warp_available()) is not None:
        print(f"skipping the warp backend: {reason}")
        backends.remove("warp")
    rows = []
    for b in backends:
        for n in args.num_envs:
            row = bench(n, b, args.device if b == "warp" else "cpu", args.iterations, args.warmup, args.raw_seconds,
                        list(args.override), args.profile)
            rows.append({"label": args.label, "commit": _commit(), "overrides": list(args.override), **row})
    kept = json.loads(args.out.read_text()) if args.out.is_file() else []
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(kept + rows, indent=2))
    print(f"{'label':>8} {'backend':>13} {'envs':>6} {'collect s':>9} {'learn s':>8} {'iter s':>7} "
          f"{'collect/s':>10} {'iter/s':>9} {'learner':>8} {'raw limit/s':>11} {'iter/raw':>8}")
    for r in rows:
        print(f"{r['label']:>8} {r['backend']:>13} {r['num_envs']:>6} {r['collection_s']:>9.3f} "
              f"{r['learning_s']:>8.3f} {r['iteration_s']:>7.3f} {r['collection_env_steps_per_s']:>10.0f} "
              f"{r['iteration_env_steps_per_s']:>9.0f} {r['learner_share']:>8.2f} "
              f"{r['raw_limit_env_steps_per_s']:>11.0f} {r['iteration_over_raw']:>8.2f}")
    print(f"env steps per second (raw limit: raw physics steps / substeps); appended to {args.out}")
    for r in rows:
        if "profile" in r:
            print_profile(r)


def print_profile(row: dict[str, Any]) -> None:
    """The profiled iterations of a row: seconds and shares per category, then the longest functions."""
    p = row["profile"]
    print(f"profile of {p['iterations']} more iterations ({row['backend']}, {row['num_envs']} robots; "
          "cProfile adds its own overhead to Python-heavy code):")
    for phase in ("collection", "learning"):
        part = p[phase]
        cats = ", ".join(f"{c} {s:.3f} s ({part['shares'][c]:.0%})" for c, s in part["seconds"].items())
        print(f"  {phase}: {part['total_s']:.3f} s = {cats}")
        for e in part["top"]:
            print(f"      {e['seconds']:8.3f} s  {e['category']:<8} {e['function'][:100]}")


if __name__ == "__main__":
    main()
