"""Benchmark the batched environment against raw batched MuJoCo and a naive per-env Python loop.

For each environment count (default 1024 and 4096), on all cores:

(a) raw: ``mujoco.batch`` stepping the same model with fixed controls, no Python between steps;
(b) env: ``LeggedEnv.step`` with random actions (control law, observations, rewards, resets included);
(c) naive: a Python loop of ``mj_step`` over one MjData per environment, as a Gymnasium-style vector env steps.

Prints a table and writes ``runs/bench/env.json`` (a list of records). Figures are physics steps per second.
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


def _timed(fn, min_seconds: float) -> tuple[int, float]:
    calls, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < min_seconds:
        fn()
        calls += 1
    return calls, elapsed


def bench(num_envs: int, seconds: float, naive_envs: int) -> dict:
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[f"env.num_envs={num_envs}"])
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
    snapshot = sim.batch.state.copy()
    stepped, elapsed = 0, 0.0
    while elapsed < seconds:
        sim.batch.state[:] = snapshot
        start = time.perf_counter()
        for _ in range(10):
            sim.step(decimation)
        elapsed += time.perf_counter() - start
        stepped += 10
    raw_rate = stepped * decimation * num_envs / elapsed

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
    return {
        "num_envs": num_envs,
        "threads": os.cpu_count(),
        "raw_physics_steps_per_s": raw_rate,
        "env_physics_steps_per_s": env_rate,
        "naive_physics_steps_per_s": naive_rate,
        "env_over_raw": env_rate / raw_rate,
        "env_over_naive": env_rate / naive_rate,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1024, 4096])
    parser.add_argument("--seconds", type=float, default=6.0, help="timing window per measurement")
    parser.add_argument("--naive-envs", type=int, default=256, help="MjData instances of the naive loop")
    parser.add_argument("--out", type=Path, default=Path("runs/bench/env.json"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    records = [bench(n, args.seconds, args.naive_envs) for n in args.num_envs]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(records, indent=2))
    print(f"{'envs':>6} {'raw (a)':>12} {'env (b)':>12} {'naive (c)':>12} {'(b)/(a)':>8} {'(b)/(c)':>8}")
    for r in records:
        print(f"{r['num_envs']:>6} {r['raw_physics_steps_per_s']:>12.0f} {r['env_physics_steps_per_s']:>12.0f} "
              f"{r['naive_physics_steps_per_s']:>12.0f} {r['env_over_raw']:>8.2f} {r['env_over_naive']:>8.2f}")
    print(f"physics steps per second; written to {args.out}")


if __name__ == "__main__":
    main()
