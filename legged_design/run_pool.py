"""Independent training runs side by side: a pool of worker processes, each on a fixed number of threads.

A stage that trains several runs that do not depend on each other (the retraining's seeds × variants, and so
``make headline`` and ``make long``) hands them to :func:`run_jobs`. With ``pool.workers`` = 1 the runs train one
after the other in this process, as they always did. With more, each run trains in a process of its own
(``spawn``: no state of this one is inherited), at most ``pool.workers`` at a time, each with ``pool.threads``
torch and MuJoCo threads.

- **The same numbers.** A run's result depends on its configuration and its thread count, not on what trains beside
  it: the floating-point kernels split their work by thread count, so a run on 1 thread differs in its last bits
  from the same run on 2 (and then, after many updates, in its policy), but two runs on 1 thread each give bit for
  bit what each gives alone on 1 thread.
- **Readable logs.** Each worker writes its run's output to ``<run>/train.log``; this process prints one line when
  a run starts and ends, and every ``progress_every_s`` the iteration each running run has reached (its
  ``progress.jsonl``).
- **Failures.** A run that fails stops the pool: the runs still training are terminated (each resumes from its last
  checkpoint when the stage runs again), the runs not started are not started, and the error names the run, its
  log and its last line.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf, open_dict

from legged_design.errors import InputError


class RunFailedError(InputError, RuntimeError):
    """A run of the pool failed; the message names it and its log."""


@dataclass
class Job:
    """One independent run: ``func(cfg, name)`` trains it into ``log_dir`` (where its ``progress.jsonl`` grows)."""

    name: str
    func: Callable[[DictConfig, str], Any]
    """A module-level function (the worker imports it by name)."""
    cfg: DictConfig
    log_dir: Path
    iterations: int = 0
    """The run's target iteration count, for the progress lines (0: unknown)."""


def with_threads(cfg: DictConfig, threads: int) -> DictConfig:
    """``cfg`` with ``threads`` torch and MuJoCo threads (0 leaves them as they are)."""
    if threads <= 0:
        return cfg
    cfg = cfg.copy()
    with open_dict(cfg):
        cfg.train.torch_threads = threads
        cfg.env.num_threads = threads
    return cfg


def _worker(func: Callable[[DictConfig, str], Any], cfg: DictConfig, name: str, log: str, out: Any) -> None:
    """A worker process: run ``func(cfg, name)`` with its output in ``log``; send ``(name, ok, result)``."""
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a", buffering=1) as stream:
        os.dup2(stream.fileno(), 1)
        os.dup2(stream.fileno(), 2)
        sys.stdout = sys.stderr = stream
        try:
            result = func(cfg, name)
            out.put((name, True, result))
        except BaseException as err:  # noqa: BLE001 - reported to the parent, which stops the pool
            traceback.print_exc()
            out.put((name, False, f"{type(err).__name__}: {err}"))


def _last_iteration(log_dir: Path) -> int | None:
    progress = log_dir / "progress.jsonl"
    if not progress.is_file():
        return None
    lines = progress.read_text().strip().splitlines()
    return len(lines) if lines else None


def _last_line(log: Path) -> str:
    if not log.is_file():
        return ""
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    return lines[-1][:200] if lines else ""


def _resolved(cfg: DictConfig) -> DictConfig:
    """``cfg`` with every interpolation resolved here, where Hydra's resolvers (``${hydra:runtime.cwd}``) work."""
    out = cfg.copy()
    OmegaConf.resolve(out)
    return out


def run_jobs(jobs: Sequence[Job], workers: int, threads: int, label: str, progress_every_s: float = 60.0,
             on_done: Callable[[Job, Any], None] | None = None) -> dict[str, Any]:
    """Run ``jobs``, at most ``workers`` at a time, each on ``threads`` threads (0: as configured); their results
    by name, in job order; ``on_done(job, result)`` right after each finishes, in this process. ``workers`` <= 1:
    one after the other in this process (output unchanged; torch's thread count restored after)."""
    names = [job.name for job in jobs]
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise RunFailedError(f"{label}: runs {twice} appear twice (the same run directory); list each seed and "
                             "variant once")
    done = on_done or (lambda job, result: None)
    if workers <= 1 or len(jobs) <= 1:
        import torch

        before = torch.get_num_threads()
        results = {}
        try:
            for job in jobs:
                results[job.name] = job.func(with_threads(job.cfg, threads), job.name)
                done(job, results[job.name])
        finally:
            torch.set_num_threads(before)
        return results
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    waiting = list(jobs)
    running: dict[str, tuple[Any, Job, float]] = {}
    results: dict[str, Any] = {}
    last_report = time.monotonic()
    print(f"[{label}] {len(jobs)} runs, {workers} at a time, {threads or 'configured'} thread(s) each; "
          f"each run's output in <run>/train.log")
    try:
        while waiting or running:
            while waiting and len(running) < workers:
                job = waiting.pop(0)
                log = job.log_dir / "train.log"
                proc = ctx.Process(target=_worker, args=(job.func, _resolved(with_threads(job.cfg, threads)),
                                                         job.name, str(log), out), name=job.name, daemon=False)
                proc.start()
                running[job.name] = (proc, job, time.monotonic())
                print(f"[{label}] {job.name} started (pid {proc.pid}; log {log})")
            try:
                name, ok, result = out.get(timeout=2.0)
            except queue.Empty:  # nobody finished: did a worker die without a word (killed, out of memory)?
                name, ok, result = None, True, None
                for n, (proc, _, _) in running.items():
                    if not proc.is_alive():  # a finished worker's message arrives before its exit; none came
                        try:
                            name, ok, result = out.get(timeout=5.0)
                        except queue.Empty:
                            name, ok, result = n, False, f"the worker exited with status {proc.exitcode} and no result"
                        break
            if name is not None:
                proc, job, started = running.pop(name)
                proc.join()
                if not ok:
                    log = job.log_dir / "train.log"
                    raise RunFailedError(f"{label} run {name} failed: {result}; log {log} (last line: "
                                         f"{_last_line(log)!r}); the other runs were stopped and resume from "
                                         "their last checkpoints when the stage runs again")
                results[name] = result
                done(job, result)
                print(f"[{label}] {name} done in {time.monotonic() - started:.0f} s "
                      f"({len(results)} of {len(jobs)})")
            if running and time.monotonic() - last_report >= progress_every_s:
                last_report = time.monotonic()
                parts = []
                for n, (_, job, _) in running.items():
                    it = _last_iteration(job.log_dir)
                    parts.append(f"{n} {it if it is not None else '-'}" + (f"/{job.iterations}" if job.iterations
                                                                         else ""))
                print(f"[{label}] iterations: {', '.join(parts)}")
    finally:
        for proc, _, _ in running.values():
            if proc.is_alive():
                proc.terminate()
        for proc, _, _ in running.values():
            proc.join(timeout=30)
    return {job.name: results[job.name] for job in jobs}
