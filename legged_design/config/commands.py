"""The named evaluation commands: one registry for every protocol that judges a policy on a command.

Selection, payload, velocity and the roll-out fine-tunes name their commands (``walk_0.3``, ``turn_0.5``, ...);
each name is a fixed (v_x [m/s], v_y [m/s], yaw rate [rad/s]) command in the robot's base frame. Configuration
keys that take command names accept exactly these.
"""

from __future__ import annotations

EVAL_COMMANDS: dict[str, tuple[float, float, float]] = {
    "stand": (0.0, 0.0, 0.0),
    "walk_0.3": (0.3, 0.0, 0.0),
    "walk_0.5": (0.5, 0.0, 0.0),
    "walk_0.6": (0.6, 0.0, 0.0),
    "turn_0.5": (0.0, 0.0, 0.5),
}
"""Command name → (v_x, v_y, yaw rate)."""

COMMAND_NAMES: tuple[str, ...] = tuple(EVAL_COMMANDS)
