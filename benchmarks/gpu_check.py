"""``make gpu-check``: one prepared check of the GPU path, sized for at most 8 minutes on one GPU.

1. **Equivalence**: the MuJoCo Warp backend against ``mujoco.batch`` with the same controls, springs, added masses
   and friction (``tests/test_warp_sim.py::test_warp_follows_mujoco_batch_with_the_same_actions_springs_and_masses``)
   on ``--device``.
2. **Throughput**: per backend and robot count, raw physics and environment steps per second
   (``benchmarks/bench_env.py``) and whole PPO iterations (``benchmarks/bench_train.py``); ``mujoco_batch`` rows
   always run on the host's cores.
3. **The paper preset**: ``preset=paper`` on ``sim.backend=warp`` for ``--paper-iterations`` PPO iterations into
   ``runs/bench/gpu_paper/``, the iteration time (median over the iterations after the first, from its
   ``progress.jsonl``) and its extrapolation to 1000 (the paper's training) and 10 000 (its retraining)
   iterations.

Writes ``runs/bench/gpu.json``: the device's name, the versions of torch, warp, mujoco and mujoco_warp, and each
part's figures and wall time. ``--device cpu`` runs the same parts on warp's CPU device at the sizes given (the
test suite runs it shrunk, so that the script stays working where no GPU is).

Packages it needs beyond the project's own (``pip install -e .[dev,warp]``): none. It imports the project, torch,
mujoco, warp-lang and mujoco-warp (the ``warp`` extra), rsl-rl-lib, hydra-core and pytest, all of which the
project's extras install; on a machine without network, bring those wheels (``pip download`` them elsewhere).
A CUDA device needs a CUDA build of torch (``make install TORCH_INDEX=https://download.pytorch.org/whl/cu128``).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
EQUIVALENCE_TEST = ("tests/test_warp_sim.py::"
                    "test_warp_follows_mujoco_batch_with_the_same_actions_springs_and_masses")


def _module(name: str) -> Any:
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def _versions() -> dict[str, str | None]:
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {}
    for package in ("torch", "warp-lang", "mujoco", "mujoco-warp", "rsl-rl-lib"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = None
    return out


def device_name(device: str) -> str:
    """The GPU's name for a CUDA device, the host's processor otherwise."""
    import torch

    if device.startswith("cuda") and torch.cuda.is_available():
        return torch.cuda.get_device_name(torch.device(device))
    return platform.processor() or platform.machine()


def equivalence(device: str) -> dict[str, Any]:
    """Run the warp / mujoco.batch equivalence test on ``device`` in a subprocess; its outcome and last line."""
    start = time.perf_counter()
    env = {**os.environ, "LEGGED_DESIGN_WARP_DEVICE": device}
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", EQUIVALENCE_TEST],
                          cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    return {"test": EQUIVALENCE_TEST, "device": device, "returncode": proc.returncode,
            "passed": proc.returncode == 0, "summary": lines[-1] if lines else proc.stderr[-500:],
            "wall_s": time.perf_counter() - start}


def paper_training(device: str, iterations: int, overrides: list[str], out: Path) -> dict[str, Any]:
    """``preset=paper`` on warp for ``iterations`` PPO iterations; the iteration time and its extrapolation."""
    run_dir = out.parent / "gpu_paper"
    shutil.rmtree(run_dir, ignore_errors=True)  # a fresh run: timings of a resumed one would mix sessions
    cmd = [sys.executable, "-m", "legged_design.stages.train", "preset=paper", "sim.backend=warp",
           f"sim.device={device}", f"train.max_iterations={iterations}", f"run_dir={run_dir}",
           "selection.enabled=false", *overrides]  # the training alone is timed, not the checkpoint judging after it
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    result: dict[str, Any] = {"command": " ".join(cmd[1:]), "returncode": proc.returncode, "wall_s": wall}
    progress = run_dir / "train" / "progress.jsonl"
    if proc.returncode != 0 or not progress.is_file():
        result["error"] = proc.stderr[-2000:]
        return result
    walls = [json.loads(line)["wall_time_s"] for line in progress.read_text().splitlines() if line.strip()]
    steps = [b - a for a, b in zip(walls, walls[1:], strict=False)]
    per_iteration = statistics.median(steps) if steps else walls[-1]
    result.update(iterations=len(walls), iteration_s=per_iteration,
                  extrapolated_1000_iterations_h=per_iteration * 1000 / 3600,
                  extrapolated_10000_iterations_h=per_iteration * 10_000 / 3600)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cuda:0", help="warp device: cuda:0, or cpu for a shrunk run")
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1024, 4096, 8192])
    parser.add_argument("--env-seconds", type=float, default=4.0, help="timing window of each env / raw rate")
    parser.add_argument("--iterations", type=int, default=3, help="timed PPO iterations per throughput row")
    parser.add_argument("--warmup", type=int, default=1, help="untimed PPO iterations before them")
    parser.add_argument("--paper-iterations", type=int, default=50)
    parser.add_argument("--paper-override", nargs="*", default=[],
                        help="Hydra overrides of the paper-preset run (e.g. env.num_envs=64 to shrink it)")
    parser.add_argument("--out", type=Path, default=Path("runs/bench/gpu.json"))
    args = parser.parse_args()
    import torch

    from legged_design.sim.warp_sim import warp_available

    if (reason := warp_available()) is not None:
        raise SystemExit(f"error: the warp backend is needed: {reason}; install the project with the warp extra")
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit(f"error: --device {args.device} needs a CUDA build of torch and a GPU; torch "
                         f"{torch.__version__} sees none (make install TORCH_INDEX=https://download.pytorch.org/"
                         "whl/cu128, or --device cpu for the shrunk check)")
    bench_env, bench_train = _module("bench_env"), _module("bench_train")
    started = time.perf_counter()
    report: dict[str, Any] = {"device": args.device, "device_name": device_name(args.device),
                              "versions": _versions(), "num_envs": list(args.num_envs)}
    print(f"[gpu-check] {report['device_name']} ({args.device}); {report['versions']}")
    report["equivalence"] = equivalence(args.device)
    print(f"[gpu-check] equivalence on {args.device}: {report['equivalence']['summary']}")
    rows = []
    for backend in ("mujoco_batch", "warp"):
        device = args.device if backend == "warp" else "cpu"
        for n in args.num_envs:
            env_row = bench_env.bench(n, args.env_seconds, 0, backend, device)
            train_row = bench_train.bench(n, backend, device, args.iterations, args.warmup, args.env_seconds, [])
            rows.append({"backend": backend, "device": device, "num_envs": n,
                         "raw_physics_steps_per_s": env_row["raw_physics_steps_per_s"],
                         "env_physics_steps_per_s": env_row["env_physics_steps_per_s"],
                         "env_over_raw": env_row["env_over_raw"], **{k: train_row[k] for k in (
                             "iteration_s", "collection_s", "learning_s", "iteration_env_steps_per_s",
                             "learner_share", "iteration_over_raw")}})
            r = rows[-1]
            print(f"[gpu-check] {backend:>12} {device:>7} {n:>6} robots: raw {r['raw_physics_steps_per_s']:.0f}, "
                  f"env {r['env_physics_steps_per_s']:.0f} physics steps/s; PPO iteration {r['iteration_s']:.2f} s "
                  f"({r['iteration_env_steps_per_s']:.0f} env steps/s, learner {r['learner_share']:.2f})")
    report["throughput"] = rows
    report["paper_preset"] = paper_training(args.device, args.paper_iterations, list(args.paper_override), args.out)
    p = report["paper_preset"]
    if "iteration_s" in p:
        print(f"[gpu-check] preset=paper on warp {args.device}: {p['iteration_s']:.2f} s per iteration; 1000 "
              f"iterations {p['extrapolated_1000_iterations_h']:.2f} h, "
              f"10 000 {p['extrapolated_10000_iterations_h']:.1f} h")
    else:
        print(f"[gpu-check] preset=paper run failed (rc {p['returncode']}): {p.get('error', '')[-300:]}")
    report["wall_s"] = time.perf_counter() - started
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"[gpu-check] {report['wall_s']:.0f} s in all; written to {args.out}")
    if not report["equivalence"]["passed"] or p["returncode"] != 0:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
