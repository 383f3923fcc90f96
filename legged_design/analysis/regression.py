"""Does an archived policy still do what its archive says it did? The walking-policy regression check.

A run's checkpoint selection (:mod:`legged_design.analysis.selection`) writes, beside the chosen checkpoint, how it
did on the held-out episodes: per judged mass and command a cell of the task definition
(:mod:`legged_design.analysis.task`: fall rate and the means of forward, lateral and yaw speed) and whether it
passed. Running the same protocol again on today's environment, physics and control, and comparing cell by cell,
says whether the policy still walks on what it was trained on:

- :func:`chosen_judgement`: the archived judgement of the chosen checkpoint;
- :func:`judgement_differences`: every cell figure that moved by more than its tolerance, every cell whose
  pass/fail changed, every cell one side lacks, one line each.

On the CPU type the archive was made on the episodes repeat bit for bit (:data:`EXACT`); on another one the
floating-point kernels differ in their last bits and a 10-second episode amplifies them, so the figures are
compared within :data:`TOLERANCE`: two or three robots of fifty for the fall rate, a few centimetres per second for
the speeds, far inside what a change of the observation layout, the control law or the physics moves.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: Largest |archived − measured| accepted per cell figure on another CPU type than the archive's.
TOLERANCE: dict[str, float] = {"fall_rate": 0.06, "vx_mean": 0.03, "vy_mean": 0.03, "vy_abs_mean": 0.03,
                               "yaw_mean": 0.05, "yaw_abs_mean": 0.05, "speed_abs_mean": 0.03}
#: The tolerance on the archive's own CPU type: the figures repeat up to rounding.
EXACT: dict[str, float] = dict.fromkeys(TOLERANCE, 1e-9)


def chosen_judgement(record: Mapping[str, Any]) -> dict[str, dict[str, dict[str, Any]]]:
    """The judged cells (``{mass: {command: cell}}``) of the checkpoint a ``selected_checkpoint.json`` chose."""
    for cand in record.get("candidates", []):
        if cand.get("checkpoint") == record.get("checkpoint") and "judged" in cand:
            return dict(cand["judged"])
    raise ValueError(f"the selection record judged no candidate named {record.get('checkpoint')!r}")


def judgement_differences(archived: Mapping[str, Mapping[str, Mapping[str, Any]]],
                          measured: Mapping[str, Mapping[str, Mapping[str, Any]]],
                          tolerance: Mapping[str, float] = TOLERANCE) -> list[str]:
    """One line per difference between two judgements (``{mass: {command: cell}}``): a cell one side lacks, a
    pass/fail that changed (with the measured reason) and a figure of ``tolerance`` that moved by more than its
    bound (a figure that is None on one side only counts as moved)."""
    lines: list[str] = []
    for mass in sorted(set(archived) | set(measured), key=float):
        a_cells, m_cells = archived.get(mass, {}), measured.get(mass, {})
        for command in sorted(set(a_cells) | set(m_cells)):
            where = f"+{float(mass):g} kg {command}"
            if command not in a_cells or command not in m_cells:
                lines.append(f"{where}: only in the {'archive' if command in a_cells else 'measurement'}")
                continue
            a, m = a_cells[command], m_cells[command]
            if bool(a.get("passes")) != bool(m.get("passes")):
                lines.append(f"{where}: {'passed' if a.get('passes') else 'failed'} in the archive, now "
                             f"{'passes' if m.get('passes') else 'fails: ' + str(m.get('why_fails'))}")
            for key, bound in tolerance.items():
                x, y = a.get(key), m.get(key)
                if x is None and y is None:
                    continue
                if x is None or y is None or abs(float(x) - float(y)) > bound:
                    shown = "none" if x is None else f"{float(x):.4f}"
                    now = "none" if y is None else f"{float(y):.4f}"
                    lines.append(f"{where}: {key} {shown} -> {now} (tolerance {bound:g})")
    return lines
