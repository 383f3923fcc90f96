"""Figure of the statics sweep: least peak motor torque against added mass."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from legged_design.analysis.statics.model import CASES, STANCES


def plot_statics(result: dict[str, Any], path: Path) -> Path:
    """Least peak motor torque against added mass: optimal pose (left) and nominal stance (right)."""
    from legged_design.analysis.plots import plt, save_figure  # sets the headless backend first

    rows = result["rows"]
    masses = [r["added_mass"] for r in rows]
    cases = [c for c in CASES if all(c in r["double"] for r in rows)]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    colors = {"double": "tab:blue", "single": "tab:red"}
    styles = {"no_spring": ("--", "o", "no spring"), "design": ("-", "s", "design")}
    for ax, key, title in zip(axes, ("min_peak_torque", "nominal_peak_torque"),
                              ("optimal admissible pose", "nominal stance (rebalanced)"), strict=True):
        for stance in STANCES:
            for case in cases:
                y = np.array([np.nan if r[stance][case][key] is None else r[stance][case][key] for r in rows])
                ls, marker, label = styles[case]
                ax.plot(masses, y, linestyle=ls, marker=marker, markersize=4, color=colors[stance],
                        label=f"{stance} support, {label}")
        ax.axhline(result["torque_limit"], color="k", linewidth=1.2, label=f"motor limit {result['torque_limit']} N·m")
        ax.set_xlabel("added base mass [kg]")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("least peak motor torque [N·m]")
    axes[1].legend(fontsize=8)
    return save_figure(fig, path)
