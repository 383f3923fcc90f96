"""Text output of the statics analysis: one line per mass while the sweep runs, and the summary of its result."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from legged_design.analysis.statics.model import STANCES


def _fmt(x: float | None) -> str:
    return "  inf" if x is None else f"{x:5.2f}"


def _num(x: float | None) -> str:
    return "inf" if x is None else f"{x:.3f}"


def format_row(row: dict[str, Any]) -> str:
    """One line per mass: optimal (nominal) peak torque per stance and case."""
    parts = [f"+{row['added_mass']:4.2f} kg"]
    for stance in STANCES:
        for case, r in row[stance].items():
            parts.append(f"{stance[0].upper()}S {case}: {_fmt(r['min_peak_torque'])} "
                         f"(nominal {_fmt(r['nominal_peak_torque'])})")
    return " | ".join(parts)


def header_line(design_file: str | Path | None) -> str:
    """What the lines of :func:`format_row` show, and which design they compare with."""
    return f"design: {design_file or 'none'}; optimal pose (nominal stance) least peak motor torque [N·m]"


def summary_lines(result: dict[str, Any]) -> list[str]:
    """The masses from which holding is impossible and, when the result has one, the design-box check."""
    lines = [f"impossible from (least peak > {result['torque_limit']} N·m), optimal pose: no spring "
             f"{result['no_spring_impossible_from_kg']}, design {result['design_impossible_from_kg']}; "
             f"nominal stance: {result['nominal_stance_impossible_from_kg']}"]
    check = result.get("design_box_check")
    if check is None:
        return lines
    for stance in STANCES:
        c = check[stance]
        lines.append(f"design box at +{check['added_mass']:g} kg, {stance} support: nominal pose "
                     f"{_num(c['nominal_pose']['no_spring_peak_torque'])} -> best design "
                     f"{_num(c['nominal_pose']['best_design_peak_torque'])} N·m; design and pose optimised "
                     f"{_num(c['optimal_pose']['best_design_peak_torque'])} N·m")
    lines.append(f"design box holds both stances under the limit: {check['under_limit']}")
    return lines
