"""The robots the env, reward and control tests run on: every bundled robot and the synthetic one kept in tests/,
and the configuration overrides that select each."""

from __future__ import annotations

from pathlib import Path

import yaml

from legged_design.config import CONF_DIR
from legged_design.robots.description import bundled_robots, robot_spec

STRIDER = Path(__file__).parent / "robots" / "strider" / "robot.yaml"
#: Bundled robots by name, the synthetic test robot by its description's path.
ROBOTS: list[str] = [*bundled_robots(), str(STRIDER)]

#: The synthetic robot's task conf (its symmetry joints, design mass, payload grid and judged commands).
STRIDER_CONF = Path(__file__).parent / "robots" / "conf" / "robot" / "strider.yaml"


def _conf_overrides(path: Path) -> list[str]:
    """A robot conf's task settings as ``++key=value`` overrides, leaf by leaf: all but its ``robot`` and ``env``
    (the env tests run on the schema's environment)."""
    data = yaml.safe_load(path.read_text())
    data.pop("robot", None)
    data.pop("env", None)
    out: list[str] = []

    def walk(node: object, prefix: str) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                walk(value, f"{prefix}.{key}" if prefix else str(key))
        else:
            shown = "[" + ",".join(str(v) for v in node) + "]" if isinstance(node, list) else str(node).lower() \
                if isinstance(node, bool) else str(node)
            out.append(f"++{prefix}={shown}")

    walk(data, "")
    return out


def robot_name(robot: str) -> str:
    return robot_spec(robot).name


def robot_overrides(robot: str) -> list[str]:
    """Overrides that select ``robot``: its config group option when it has one (``robot=<name>``, with its task
    tunings), else the schema's defaults with the description by name or path (and, for the synthetic robot, its
    conf's task settings)."""
    name = robot_name(robot)
    if (CONF_DIR / "robot" / f"{name}.yaml").is_file():
        return [f"robot={name}"]
    chosen = [f"robot.path={robot}"] if robot.endswith(".yaml") else [f"robot.name={robot}"]
    return ["~robot", *chosen, *(_conf_overrides(STRIDER_CONF) if robot == str(STRIDER) else ())]
