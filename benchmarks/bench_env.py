"""Benchmark the batched environment against raw batched physics and a naive per-env Python loop.

For each simulation backend (``--backend``: mujoco_batch, warp; ``sim.backend``) and environment count (default
1024 and 4096):

(a) raw: the backend stepping the same model with fixed controls, no Python between steps (``mujoco.batch`` on
    all cores; MuJoCo Warp on ``--device``, one CUDA graph per policy step on a GPU);
(b) env: ``LeggedEnv.step`` with random actions (control law, observations, rewards, resets included);
(c) naive: a Python loop of ``mj_step`` over one MjData per environment, as a Gymnasium-style vector env steps
    (measured once per environment count, on the mujoco_batch rows; null on the others).

Prints a table and writes ``runs/bench/env.json`` (a list of records, each with ``backend`` and ``device``).
Figures are physics steps per second. On a GPU, e.g.::

    python benchmarks/bench_env.py --backend warp --device cuda:0 --num-envs 1024 4096 8192
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import mujoco
import numpy as np
import torch
from hydra import compose, initialize_config_dir

from legged_design.config import CONF_DIR
from legged_design.envs.legged_env import LeggedEnv
from legged_design.sim import BACKENDS
from legged_design.sim.throughput import raw_physics_rate
from legged_design.sim.warp_sim import warp_available


def _timed(fn, min_seconds: float) -> tuple[int, float]:
    calls, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < min_seconds:
        fn()
        calls += 1
    return calls, elapsed


def bench(num_envs: int, seconds: float, naive_envs: int, backend: str = "mujoco_batch",
          device: str = "cpu") -> dict:
    overrides = [f"env.num_envs={num_envs}", f"sim.backend={backend}", f"sim.device={device}"]
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    env = LeggedEnv(cfg)
    decimation = env.decimation
    gen = torch.Generator().manual_seed(0)

    def env_step() -> None:
        env.step(0.5 * torch.randn(num_envs, env.num_actions, generator=gen))

    for _ in range(20):
        env_step()
    calls, elapsed = _timed(env_step, seconds)
    env_rate = calls * decimation * num_envs / elapsed

    # (a) the same batch and model, fixed controls, nothing between steps. The states are restored to the
    # env's (walking, resetting robots) every 10 steps, so that (a) does not time robots lying on the floor;
    # only the stepping is timed.
    sim = env.sim
    snapshot = sim.snapshot()
    raw_rate = raw_physics_rate(sim, decimation, seconds)
    record = {
        "backend": backend,
        "device": sim.device,
        "num_envs": num_envs,
        # warp's CPU device runs its kernels on one thread
        "threads": os.cpu_count() if backend == "mujoco_batch" else 1,
        "raw_physics_steps_per_s": raw_rate,
        "env_physics_steps_per_s": env_rate,
        "naive_physics_steps_per_s": None,
        "env_over_raw": env_rate / raw_rate,
        "env_over_naive": None,
    }
    if backend != "mujoco_batch" or naive_envs <= 0:
        return record

    # (c) what a Gymnasium-style vector env does per environment and step: write the action, mj_step with
    # frame skip, build the observation from qpos/qvel, a reward and a termination check, then stack the
    # observations. Same snapshot states and restores as (a); timed on a subset of environments (the rate per
    # environment is what matters) and only while stepping.
    model = sim.get_model(0)
    count = min(naive_envs, num_envs)
    datas = [mujoco.MjData(model) for _ in range(count)]
    spec = mujoco.mjtState.mjSTATE_INTEGRATION

    def restore() -> None:
        for i, d in enumerate(datas):
            mujoco.mj_setState(model, d, snapshot[i], spec)

    def naive_step() -> None:
        observations, rewards = [], []
        for d in datas:
            d.ctrl[:] = d.ctrl  # the action write of a Gymnasium step (the snapshot's controls)
            mujoco.mj_step(model, d, decimation)
            observations.append(np.concatenate([d.qpos[2:], d.qvel]))
            rewards.append(d.qvel[0])
            _ = d.qpos[2] < 0.15
        np.stack(observations)

    stepped, elapsed = 0, 0.0
    while elapsed < seconds:
        restore()
        start = time.perf_counter()
        for _ in range(10):
            naive_step()
        elapsed += time.perf_counter() - start
        stepped += 10
    naive_rate = stepped * decimation * count / elapsed
    record.update(naive_physics_steps_per_s=naive_rate, env_over_naive=env_rate / naive_rate)
    return record


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1024, 4096])
    parser.add_argument("--backend", nargs="+", default=list(BACKENDS), choices=BACKENDS,
                        help="simulation backends to time (warp is left out when it is not installed)")
    parser.add_argument("--device", default="cpu", help="warp device of the warp rows (cpu, cuda:0)")
    parser.add_argument("--seconds", type=float, default=6.0, help="timing window per measurement")
    parser.add_argument("--naive-envs", type=int, default=256, help="MjData instances of the naive loop")
    parser.add_argument("--out", type=Path, default=Path("runs/bench/env.json"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    backends = list(args.backend)
    if "warp" in backends and (reason := warp_available()) is not None:
        print(f"skipping the warp backend: {reason}")
        backends.remove("warp")
    records = [bench(n, args.seconds, args.naive_envs, b, args.device if b == "warp" else "cpu")
               for b in backends for n in args.num_envs]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(records, indent=2))

    def fmt(x: float | None, spec: str) -> str:
        return "-" if x is None else format(x, spec)

    print(f"{'backend':>13} {'device':>7} {'envs':>6} {'raw (a)':>12} {'env (b)':>12} {'naive (c)':>12} "
          f"{'(b)/(a)':>8} {'(b)/(c)':>8}")
    for r in records:
        print(f"{r['backend']:>13} {r['device']:>7} {r['num_envs']:>6} {r['raw_physics_steps_per_s']:>12.0f} "
              f"{r['env_physics_steps_per_s']:>12.0f} {fmt(r['naive_physics_steps_per_s'], '.0f'):>12} "
              f"{r['env_over_raw']:>8.2f} {fmt(r['env_over_naive'], '.2f'):>8}")
    print(f"physics steps per second; written to {args.out}")


if __name__ == "__main__":
    main()
