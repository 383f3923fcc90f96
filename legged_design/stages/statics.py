"""Stage ``statics``: the physics ceiling of payload, the least peak motor torque that holds a stance.

For every added base mass of ``statics.masses`` (default 0 … 4 kg in 0.25 kg steps), the least peak motor torque
(max over the joints of |τ_motor|) with which the robot holds double and single support quasi-statically,
minimised over its admissible poses (:mod:`legged_design.analysis.statics`), without springs and with a spring
design: ``statics.design_file``, or else the run's ``design/mass_3/theta.json`` when it exists. The lowest mass
whose least peak exceeds the motor limit (``control.torque_limit``) is the mass from which holding the stance,
hence walking, is physically impossible. The design-box check asks whether any design of ``design.bounds`` holds
the stances at ``statics.design_box_mass`` under the limit.

Writes ``<run_dir>/eval/statics.json`` and ``statics.png``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from legged_design.analysis.statics import (
    STANCES,
    StaticsOptions,
    check_masses,
    read_design_file,
    statics_sweep,
)
from legged_design.design.params import DesignBounds
from legged_design.paths import RunPaths
from legged_design.robots.description import load_robot
from legged_design.stages.common import stage_main, write_json

#: The design a run's statics compare with when ``statics.design_file`` is empty.
DEFAULT_DESIGN_MASS = 3.0


def resolve_design_file(design_file: str, paths: RunPaths) -> Path | None:
    """``statics.design_file`` when set, else the run's ``design/mass_3/theta.json`` when it exists, else None."""
    if str(design_file):
        return Path(str(design_file))
    default = paths.theta(DEFAULT_DESIGN_MASS)
    return default if default.is_file() else None


def statics_options(sc: Any) -> StaticsOptions:
    options = StaticsOptions(friction=float(sc.friction), swing_clearance=float(sc.swing_clearance),
                             max_base_tilt=float(sc.max_base_tilt), knee_flexion_min=float(sc.knee_flexion_min),
                             foot_separation_min=float(sc.foot_separation_min),
                             random_starts=int(sc.random_starts))
    options.check()
    return options


def evaluate_statics(cfg: DictConfig) -> dict[str, Any]:
    paths = RunPaths.of(cfg)
    sc = cfg.statics
    masses = check_masses(list(sc.masses))
    box_mass = check_masses([sc.design_box_mass])[0]
    options = statics_options(sc)
    design_file = resolve_design_file(sc.design_file, paths)
    theta = None if design_file is None else read_design_file(design_file)
    robot = load_robot(cfg.robot.name)
    box = DesignBounds.from_config(cfg.design.bounds)
    print(f"[statics] design: {design_file or 'none'}; optimal pose (nominal stance) least peak motor torque [N·m]")
    result = statics_sweep(robot, masses, theta, torque_limit=float(cfg.control.torque_limit), options=options,
                           box=box, box_mass=box_mass, progress=lambda line: print(f"[statics] {line}"))
    result["design_file"] = None if design_file is None else str(design_file)
    result["figure"] = str(plot_statics(result, paths.eval / "statics.png"))
    write_json(paths.eval / "statics.json", result)
    print(f"[statics] impossible from (least peak > {result['torque_limit']} N·m), optimal pose: no spring "
          f"{result['no_spring_impossible_from_kg']}, design {result['design_impossible_from_kg']}; nominal stance: "
          f"{result['nominal_stance_impossible_from_kg']}")
    check = result["design_box_check"]
    for stance in STANCES:
        c = check[stance]
        print(f"[statics] design box at +{check['added_mass']:g} kg, {stance} support: nominal pose "
              f"{_num(c['nominal_pose']['no_spring_peak_torque'])} -> best design "
              f"{_num(c['nominal_pose']['best_design_peak_torque'])} N·m; design and pose optimised "
              f"{_num(c['optimal_pose']['best_design_peak_torque'])} N·m")
    print(f"[statics] design box holds both stances under the limit: {check['under_limit']}")
    print(f"[statics] wrote {paths.eval / 'statics.json'}")
    return result


def _num(x: float | None) -> str:
    return "inf" if x is None else f"{x:.3f}"


def plot_statics(result: dict[str, Any], path: Path) -> Path:
    """Least peak motor torque against added mass: optimal pose (left) and nominal stance (right)."""
    from legged_design.analysis.plots import plt, save_figure  # sets the headless backend first

    rows = result["rows"]
    masses = [r["added_mass"] for r in rows]
    cases = [c for c in ("no_spring", "design") if all(c in r["double"] for r in rows)]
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


@stage_main
def main(cfg: DictConfig) -> None:
    """Quasi-static torque ceiling of payload: ``python -m legged_design.stages.statics``."""
    evaluate_statics(cfg)


if __name__ == "__main__":
    main()
