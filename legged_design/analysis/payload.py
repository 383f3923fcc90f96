"""Payload capacity: the largest added base mass a policy carries, per command and overall.

Protocol: ``num_envs`` robots per (command, mass) pair walk for ``duration_s`` after ``settle_s`` with no noise or
pushes, at every added mass of the grid ``0, step, 2 step, ... max``. A pair **passes** when at most
``max_fall_rate`` of its robots fell. The capacity for one command is the largest grid mass up to which every
mass passes (a failure at a lighter mass caps it there; ``None`` when the policy fails at 0 kg already); the
overall capacity is the smallest capacity of the ``required`` commands (stand, walk 0.3 m/s, turn 0.5 rad/s by
default): a payload the robot cannot stand or turn with is not carried.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

#: Command name -> (vx, vy, yaw rate).
COMMANDS: dict[str, tuple[float, float, float]] = {
    "stand": (0.0, 0.0, 0.0),
    "walk_0.3": (0.3, 0.0, 0.0),
    "walk_0.5": (0.5, 0.0, 0.0),
    "walk_0.6": (0.6, 0.0, 0.0),
    "turn_0.5": (0.0, 0.0, 0.5),
}


def capacity(masses: Sequence[float], fall_rates: Sequence[float], max_fall_rate: float) -> float | None:
    """Largest mass up to which every mass of the (increasing) grid has a fall rate <= ``max_fall_rate``."""
    best = None
    for m, f in sorted(zip(masses, fall_rates, strict=True)):
        if not (np.isfinite(f) and f <= max_fall_rate):
            break
        best = float(m)
    return best


def overall_capacity(per_command: Mapping[str, float | None], required: Sequence[str]) -> float | None:
    """The smallest capacity among the required commands (None if any of them fails at the lightest mass)."""
    caps = [per_command[c] for c in required]
    return None if any(c is None for c in caps) else float(min(caps))


def mass_grid(max_mass: float, step: float) -> list[float]:
    n = int(round(max_mass / step))
    return [round(i * step, 6) for i in range(n + 1)]


def payload_sweep(env: Any, policy: Any, commands: Mapping[str, Sequence[float]], masses: Sequence[float],
                  robots: int, duration_s: float, settle_s: float, max_fall_rate: float,
                  required: Sequence[str]) -> dict[str, Any]:
    """Evaluate one policy at every (command, mass) pair in one batched run of ``env`` (robots x pairs envs)."""
    from legged_design.analysis.evaluation import run_policy

    pairs = [(name, float(m)) for name in commands for m in masses]
    if env.num_envs != robots * len(pairs):
        raise ValueError(f"the env has {env.num_envs} robots, the sweep needs {robots} x {len(pairs)}")
    cmd = np.repeat(np.asarray([commands[name] for name, _ in pairs], dtype=np.float64), robots, axis=0)
    mass = np.repeat([m for _, m in pairs], robots)
    run = run_policy(env, policy, cmd, mass, float(duration_s), float(settle_s))
    out: dict[str, Any] = {}
    for name in commands:
        rows = []
        for i, (c, m) in enumerate(pairs):
            if c != name:
                continue
            sel = slice(i * robots, (i + 1) * robots)
            ok = run.alive[:, sel] & ~run.fell[None, sel]
            vx = run.base_lin_vel[:, sel, 0]
            yaw = run.base_ang_vel[:, sel, 2]
            rows.append({"added_mass": m, "fall_rate": float(run.fell[sel].mean()),
                         "vx_mean": float(vx[ok].mean()) if ok.any() else None,
                         "yaw_mean": float(yaw[ok].mean()) if ok.any() else None})
        out[name] = {"curve": rows,
                     "capacity_kg": capacity([r["added_mass"] for r in rows], [r["fall_rate"] for r in rows],
                                             max_fall_rate),
                     "fall_rate_at_0kg": rows[0]["fall_rate"] if rows and rows[0]["added_mass"] == 0.0 else None}
    return {"commands": out, "capacity_kg": overall_capacity({k: v["capacity_kg"] for k, v in out.items()},
                                                             required)}
