"""The raw batched-physics rate: the ceiling every environment and training throughput is compared with.

:func:`raw_physics_rate` steps a simulator's batch with the controls it holds and nothing between the calls, from
a snapshot of its current state (restored every ``restore_every`` calls, so that robots lying on the floor after
a fall are not what is timed). Only the stepping is timed. The benchmarks (``benchmarks/bench_env.py``,
``benchmarks/bench_train.py``) report environment and training rates as a share of it, at the same robot count.
"""

from __future__ import annotations

import time
from typing import Any


def raw_physics_rate(sim: Any, substeps: int, seconds: float, restore_every: int = 10) -> float:
    """Physics steps per second (robots × substeps per second of stepping) of ``sim`` stepping ``substeps`` per
    call, over at least ``seconds`` of stepping, without the substep program of an environment (its motor
    envelope or velocity law, ``legged_design.sim.drive``); its state and program are put back afterwards."""
    snapshot = sim.snapshot()
    drive, record = sim.drive, sim.record_substeps
    stepped, elapsed = 0, 0.0
    try:
        sim.record_substeps = False
        sim.configure_drive(None)
        for _ in range(2):  # untimed: a graph backend runs the bare substeps once directly, then captures them
            sim.step(substeps)
        while elapsed < seconds:
            sim.restore(snapshot)
            start = time.perf_counter()
            for _ in range(restore_every):
                sim.step(substeps)
            elapsed += time.perf_counter() - start
            stepped += restore_every
    finally:
        sim.configure_drive(drive)
        sim.record_substeps = record
        sim.restore(snapshot)
    return stepped * substeps * sim.num_envs / elapsed
