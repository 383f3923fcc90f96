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

The machine's limits (``--threads 1 2 --flops --side-by-side --repeat 2``): rows at each thread count,
alternating; with ``--flops`` one update's floating-point operations (counted, forward and backward) over its
time against this machine's large-matmul rate at the same thread count; with ``--side-by-side`` two copies on one
thread each at once, against one process on two threads doing the same work one iteration after the other.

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


def update_flops(runner: OnPolicyRunner) -> float:
    """Floating-point operations of one PPO update (every epoch and minibatch, forward and backward), counted by
    :class:`torch.utils.flop_counter.FlopCounterMode` over one more iteration's real update."""
    from torch.utils.flop_counter import FlopCounterMode

    update = runner.alg.update
    counted: dict[str, float] = {}

    def counting(*args: Any, **kwargs: Any) -> Any:
        with FlopCounterMode(display=False) as counter:
            out = update(*args, **kwargs)
        counted["flops"] = float(counter.get_total_flops())
        return out

    runner.alg.update = counting  # type: ignore[method-assign]
    try:
        runner.learn(num_learning_iterations=1, init_at_random_ep_len=False)
    finally:
        runner.alg.update = update  # type: ignore[method-assign]
    return counted["flops"]


def matmul_rate(size: int = 2048, repeats: int = 8) -> float:
    """This machine's large-matmul rate at torch's current thread count [GFLOP/s]: the best of ``repeats``
    float32 ``size`` x ``size`` products (2 size³ operations each)."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    torch.mm(a, b)  # warm the kernels
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        torch.mm(a, b)
        best = min(best, time.perf_counter() - t0)
    return 2.0 * size**3 / best / 1e9


def bench(num_envs: int, backend: str, device: str, iterations: int, warmup: int, raw_seconds: float,
          overrides: list[str], profile: int = 0, flops: bool = False) -> dict[str, Any]:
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
    counted: dict[str, float] = {}
    if flops:
        gflop = update_flops(runner) / 1e9
        peak = matmul_rate()
        counted = {"update_gflop": gflop, "update_gflops_per_s": gflop / learn, "matmul_gflops_per_s": peak,
                   "update_over_matmul": gflop / learn / peak}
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
        "iteration_over_raw": steps / (collect + learn) / limit, **counted,
        **({"profile": profiled} if profiled is not None else {}),
    }


def side_by_side(args: argparse.Namespace, num_envs: int, backend: str) -> dict[str, Any]:
    """Two copies of this benchmark at once, each on one thread (``--threads 1``): each one's row and their
    combined env steps per second, the same total work as one process doing both one after the other."""
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        outs = [Path(tmp) / f"pair_{i}.json" for i in range(2)]
        cmd = [sys.executable, __file__, "--num-envs", str(num_envs), "--backend", backend, "--device", args.device,
               "--iterations",
               str(args.iterations), "--warmup", str(args.warmup), "--raw-seconds", str(args.raw_seconds),
               "--threads", "1", "--label", f"{args.label}-pair", "--override", *args.override]
        procs = [subprocess.Popen([*cmd, "--out", str(o)], stdout=subprocess.DEVNULL) for o in outs]
        if any(p.wait() != 0 for p in procs):
            raise SystemExit("a side-by-side copy failed")
        rows = [json.loads(o.read_text())[-1] for o in outs]
    return {"pair": rows, "pair_iteration_env_steps_per_s": sum(r["iteration_env_steps_per_s"] for r in rows),
            "pair_collection_env_steps_per_s": sum(r["collection_env_steps_per_s"] for r in rows)}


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
    parser.add_argument("--threads", type=int, nargs="+", default=[0],
                        help="rows at each torch and MuJoCo thread count (0: as configured), alternating")
    parser.add_argument("--flops", action="store_true",
                        help="count one update's FLOPs and compare its rate with the machine's large-matmul rate")
    parser.add_argument("--side-by-side", action="store_true",
                        help="after each row, two copies on one thread each at once (the same total work)")
    parser.add_argument("--repeat", type=int, default=1, help="alternate the thread counts this many times")
    parser.add_argument("--out", type=Path, default=Path("runs/bench/train.json"))
    args = parser.parse_args()
    backends = list(args.backend)
    if "warp" in backends and (reason := warp_available()) is not None:
        print(f"skipping the warp backend: {reason}")
        backends.remove("warp")
    rows = []
    for _ in range(args.repeat):
        for b in backends:
            for n in args.num_envs:
                for threads in args.threads:
                    extra = [f"train.torch_threads={threads}", f"env.num_threads={threads}"] if threads else []
                    row = bench(n, b, args.device if b == "warp" else "cpu", args.iterations, args.warmup,
                                args.raw_seconds, [*args.override, *extra], args.profile, args.flops)
                    rows.append({"label": args.label, "commit": _commit(), "overrides": [*args.override, *extra],
                                 **row})
                if args.side_by_side:
                    pair = side_by_side(args, n, b)
                    rows.append({"label": f"{args.label}-2x1", "commit": _commit(), "backend": b, "num_envs": n,
                                 **pair})
    kept = json.loads(args.out.read_text()) if args.out.is_file() else []
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(kept + rows, indent=2))
    print(f"{'label':>8} {'backend':>13} {'envs':>6} {'collect s':>9} {'learn s':>8} {'iter s':>7} "
          f"{'collect/s':>10} {'iter/s':>9} {'learner':>8} {'raw limit/s':>11} {'iter/raw':>8}")
    for r in rows:
        if "pair" in r:
            each = " and ".join(f"{p['iteration_env_steps_per_s']:.0f}" for p in r["pair"])
            print(f"{r['label']:>8} {r['backend']:>13} {r['num_envs']:>6}  two 1-thread processes at once: "
                  f"{each} env steps/s, {r['pair_iteration_env_steps_per_s']:.0f} together")
            continue
        print(f"{r['label']:>8} {r['backend']:>13} {r['num_envs']:>6} {r['collection_s']:>9.3f} "
              f"{r['learning_s']:>8.3f} {r['iteration_s']:>7.3f} {r['collection_env_steps_per_s']:>10.0f} "
              f"{r['iteration_env_steps_per_s']:>9.0f} {r['learner_share']:>8.2f} "
              f"{r['raw_limit_env_steps_per_s']:>11.0f} {r['iteration_over_raw']:>8.2f}")
    print(f"env steps per second (raw limit: raw physics steps / substeps); appended to {args.out}")
    for r in rows:
        if "update_gflop" in r:
            print(f"{r['label']:>8} {r['torch_threads']} thread(s): update {r['update_gflop']:.1f} GFLOP in "
                  f"{r['learning_s']:.3f} s = {r['update_gflops_per_s']:.1f} GFLOP/s; large matmul "
                  f"{r['matmul_gflops_per_s']:.1f} GFLOP/s; update at {100 * r['update_over_matmul']:.0f} % of it")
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
