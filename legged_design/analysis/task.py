"""The task: what it means for a policy to do a command, one definition for every evaluation of a trained policy
(checkpoint selection, maximum velocity, payload capacity, cost of transport).

A **cell** is what the robots of one policy did at one command and one added mass: the share of them that fell
(``fall_rate``) and, over the robots that stayed up, the means of their window means (a robot's own mean over the
measured window, so the sway of a gait averages out): forward speed ``vx_mean``, lateral ``vy_mean`` and
``vy_abs_mean`` (of |v_y|), yaw rate ``yaw_mean`` and ``yaw_abs_mean`` (of |ω|), planar speed ``speed_abs_mean``
(of |(v_x, v_y)|). :func:`task_cell` takes them from a
:func:`~legged_design.analysis.evaluation.tracking_summary`.

A cell **passes** a command (:func:`task_passes`; :func:`why_fails` names the first reason it does not) when at
most ``task.max_fall_rate`` of its robots fell and the robots that stayed up do the task of the command
(thresholds: :class:`~legged_design.config.evaluation.TaskConfig`):

- walking at v > 0 (no lateral or yaw command): the mean forward speed lies within ``walk_speed_tolerance`` of v
  and is at least ``walk_min_speed``; the mean |lateral speed| is at most ``walk_max_lateral_speed`` and the mean
  |yaw rate| at most ``walk_max_yaw_rate``;
- turning in place at ω ≠ 0: the mean yaw rate has the sign of ω and at least ``turn_min_fraction`` of |ω|;
- standing (the zero command): the mean planar speed is at most ``stand_max_speed`` and the mean |yaw rate| at
  most ``stand_max_yaw_rate``.

Other commands (walking backwards, sideways, walking while turning) have no task definition here and are
refused. A cell without a robot that stayed up does no task. :func:`last_passing` is the monotone reading of a
sequence of judgements (payload capacity over masses, maximum velocity over commands): the last level of the
unbroken run of passes from the first.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

#: What a cell holds (:func:`task_cell`): the fall rate and the means the definition reads.
TASK_CELL_KEYS: tuple[str, ...] = ("fall_rate", "vx_mean", "vy_mean", "vy_abs_mean", "yaw_mean", "yaw_abs_mean",
                                   "speed_abs_mean")
#: Slack of the comparisons with a threshold: a value on a bound passes despite rounding (0.45 - 0.3 > 0.15).
_SLACK = 1e-9


def task_value(node: Any, key: str) -> Any:
    """``node.key`` of a dataclass or ``node[key]`` of a mapping (a DictConfig is both): a threshold of a task."""
    return node[key] if isinstance(node, Mapping) else getattr(node, key)


def _number(x: Any) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def command_kind(command: Sequence[float]) -> str:
    """``walk``, ``turn`` or ``stand`` for a (v_x, v_y, yaw rate) command; a ValueError for any other."""
    vx, vy, yaw = (float(c) for c in command)
    if vy == 0.0 and yaw == 0.0 and vx >= 0.0:
        return "walk" if vx > 0.0 else "stand"
    if vx == 0.0 and vy == 0.0:
        return "turn"
    raise ValueError(f"no task is defined for the command (v_x, v_y, yaw rate) = ({vx:g}, {vy:g}, {yaw:g}): "
                     "only walking forward, turning in place and standing are judged")


def task_cell(summary: Mapping[str, Any]) -> dict[str, float | None]:
    """The cell of :data:`TASK_CELL_KEYS` from a tracking summary (a mean without a robot that stayed up: None)."""
    return {k: _number(summary.get(k)) for k in TASK_CELL_KEYS}


def falls_pass(cell: Mapping[str, Any], task: Any) -> bool:
    """The bound on falls alone: at most ``task.max_fall_rate`` of the robots fell (the falls-only judgement)."""
    f = _number(cell.get("fall_rate"))
    return f is not None and f <= float(task_value(task, "max_fall_rate")) + _SLACK


def why_fails(cell: Mapping[str, Any], command: Sequence[float], task: Any) -> str | None:
    """Why the cell does not pass ``command`` under ``task`` (the first reason, in words), or None when it passes."""
    kind = command_kind(command)
    bound = float(task_value(task, "max_fall_rate"))
    fall = _number(cell.get("fall_rate"))
    if fall is None:
        return "no fall rate measured"
    if not falls_pass(cell, task):
        return f"falls {100 * fall:.0f} % > {100 * bound:g} %"
    vx = _number(cell.get("vx_mean"))
    if vx is None:
        return "no robot stayed up"
    if kind == "walk":
        v = float(command[0])
        tol, least = float(task_value(task, "walk_speed_tolerance")), float(task_value(task, "walk_min_speed"))
        if abs(vx - v) > tol * v + _SLACK:
            return f"forward speed {vx:.3f} m/s outside {v:g} m/s ± {100 * tol:g} %"
        if vx < least - _SLACK:
            return f"forward speed {vx:.3f} m/s below {least:g} m/s"
        return (_above(cell, "vy_abs_mean", task, "walk_max_lateral_speed", "lateral speed", "m/s")
                or _above(cell, "yaw_abs_mean", task, "walk_max_yaw_rate", "yaw rate", "rad/s"))
    if kind == "turn":
        w, share = float(command[2]), float(task_value(task, "turn_min_fraction"))
        yaw = _number(cell.get("yaw_mean"))
        if yaw is None or math.copysign(1.0, w) * yaw < share * abs(w) - _SLACK:
            shown = yaw if yaw is not None else float("nan")
            return f"yaw rate {shown:.3f} rad/s short of {100 * share:g} % of {w:g} rad/s in its direction"
        return None
    return (_above(cell, "speed_abs_mean", task, "stand_max_speed", "planar speed", "m/s")
            or _above(cell, "yaw_abs_mean", task, "stand_max_yaw_rate", "yaw rate", "rad/s"))


def _above(cell: Mapping[str, Any], key: str, task: Any, bound: str, what: str, unit: str) -> str | None:
    """Why the cell's mean ``key`` breaks the upper bound ``task.<bound>`` (missing counts as broken), or None."""
    value, most = _number(cell.get(key)), float(task_value(task, bound))
    if value is None or value > most + _SLACK:
        return f"{what} {value if value is not None else float('nan'):.3f} {unit} above {most:g} {unit}"
    return None


def task_passes(cell: Mapping[str, Any], command: Sequence[float], task: Any) -> bool:
    """Whether the cell passes ``command``: few enough falls and the task done (the module docstring)."""
    return why_fails(cell, command, task) is None


def last_passing(passes: Sequence[bool]) -> int | None:
    """Index of the last judgement of the unbroken run of passes from the first (None when the first fails): a
    pass after a failure does not count."""
    last = None
    for i, ok in enumerate(passes):
        if not ok:
            break
        last = i
    return last
