"""The configuration's single homes: every default in the schema, presets that only size, values checked at
composition, no schema key that nothing reads, and no copy of a schema fact as a literal in the package."""

from __future__ import annotations

import ast
import dataclasses
import math
import re
import subprocess
import sys
import typing
from pathlib import Path
from typing import Any

import pytest
import yaml
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import legged_design
from legged_design.config import CONF_DIR
from legged_design.config.checks import CHECK, check_values, numeric_fields
from legged_design.config.saved import load_saved_config
from legged_design.config.schema import Config, check_config
from legged_design.errors import ConfigError

PACKAGE = Path(legged_design.__file__).resolve().parent
ROOT = PACKAGE.parent

#: Keys a preset may set: how many robots, iterations, evaluations, seeds, grid points and network units, and
#: how long an episode of a protocol lasts. Anything else would switch the method.
SIZE_KEY = re.compile(
    r"(^|\.)(num_envs|max_iterations|num_steps_per_env|save_interval|hidden_dims|budget|num_initial|num_restarts|"
    r"raw_samples|warmup_steps|num_samples|thinning|seeds|eval_seeds|duration_s|settle_s|video_seconds|v_max|"
    r"v_step|velocities|masses|max_mass|mass_step|random_starts|max_rounds|fine_tune_iterations|map_resolution|"
    r"map_robots|max_candidates|fine_tune_rounds|prediction_designs)$"
)


def _compose(*overrides: str) -> Any:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def _flat(node: Any, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    if isinstance(node, dict) and node:
        for k, v in node.items():
            out |= _flat(v, f"{prefix}{k}.")
    else:
        out[prefix[:-1]] = node
    return out


def _schema_default(path: list[str]) -> Any:
    """The schema's default at a dotted path (an entry of a ``dict[str, dataclass]`` map takes the dataclass's
    defaults); ``KeyError`` where the schema has none (an entry of a free-form map such as reward weights)."""
    cls: Any = Config
    node: Any = OmegaConf.to_container(OmegaConf.structured(Config), resolve=False)
    for key in path:
        if dataclasses.is_dataclass(cls):
            hints = typing.get_type_hints(cls)
            if key not in hints:
                raise KeyError(".".join(path))
            cls, node = hints[key], node[key]
        elif typing.get_origin(cls) is dict and dataclasses.is_dataclass(typing.get_args(cls)[1]):
            cls = typing.get_args(cls)[1]
            node = OmegaConf.to_container(OmegaConf.structured(cls))
        else:
            raise KeyError(".".join(path))
    return node


GROUP_PACKAGES = {"control": "control", "rewards": "rewards", "env/observations": "env.observations", "preset": "",
                  "robot": ""}


def _yaml_leaves() -> list[tuple[Path, str, Any]]:
    out = []
    for group, package in GROUP_PACKAGES.items():
        for path in sorted((CONF_DIR / group).glob("*.yaml")):
            data = yaml.safe_load(path.read_text()) or {}
            data.pop("defaults", None)
            for key, value in _flat(data).items():
                out.append((path, f"{package}.{key}" if package else key, value))
    return out


def test_no_yaml_group_restates_a_schema_default():
    restated = []
    leaves = _yaml_leaves()
    robot_keys = {key for path, key, _ in leaves if path.parent.name == "robot"}
    for path, key, value in leaves:
        if key == "preset":
            continue
        if path.parent.name == "preset" and key in robot_keys:
            continue  # a preset composes after the robot's conf: its size replaces the robot's, default or not
        try:
            default = _schema_default(key.split("."))
        except KeyError:
            continue  # an entry of a free-form map (a reward weight, an observation term): the option's data
        if default == value:
            restated.append(f"{path.relative_to(CONF_DIR)}: {key} = {value!r}")
    assert not restated, "YAML restates the schema's default (delete the line): " + "; ".join(restated)


def test_the_restated_default_check_fails_on_a_restated_value():
    # the check above can fail: the schema's own value found through the same lookup
    assert _schema_default(["env", "num_envs"]) == OmegaConf.structured(Config).env.num_envs
    assert _schema_default(["env", "observations", "policy", "joint_pos", "noise"]) == 0.0
    with pytest.raises(KeyError):
        _schema_default(["rewards", "scales", "tracking_lin_vel"])


def test_presets_differ_from_the_default_only_in_size_keys():
    quick = _flat(OmegaConf.to_container(_compose("preset=quick"), resolve=True))
    for preset in ("paper", "tiny"):
        other = _flat(OmegaConf.to_container(_compose(f"preset={preset}"), resolve=True))
        changed = sorted(k for k in quick.keys() | other.keys() if quick.get(k) != other.get(k) and k != "preset")
        method = [k for k in changed if not SIZE_KEY.search(k)]
        assert not method, f"preset={preset} changes method keys: {method}"
        assert changed, f"preset={preset} changes nothing"
    # the quick preset is the schema's size: it sets nothing but its name
    assert (yaml.safe_load((CONF_DIR / "preset" / "quick.yaml").read_text()) or {}) == {"preset": "quick"}


def test_every_numeric_schema_key_declares_its_range():
    undeclared = [key for key, _cls, f in numeric_fields(Config) if CHECK not in f.metadata]
    assert not undeclared, f"numeric keys without a declared range: {undeclared}"


def _bad(key: str, cls: type, f: dataclasses.Field[Any]) -> Any:
    check = f.metadata[CHECK]
    bad = check.out_of_range()
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
    if isinstance(default, dict):
        return {**default, "x": bad} if default else {"x": bad}
    if isinstance(default, list):
        if check.row_length is not None:
            return [[bad] * check.row_length]
        return [bad] * max(1, check.length or 1)
    return bad


@pytest.fixture(scope="module")
def tiny_cfg() -> Any:
    return _compose("preset=tiny")


@pytest.mark.parametrize("key,cls,f", numeric_fields(Config), ids=[k for k, _, _ in numeric_fields(Config)])
def test_every_numeric_key_out_of_range_is_refused_naming_it(tiny_cfg, key, cls, f):
    cfg = tiny_cfg.copy()
    OmegaConf.set_struct(cfg, False)
    value = _bad(key, cls, f)
    OmegaConf.update(cfg, key, value, merge=False, force_add=True)
    with pytest.raises(ConfigError) as err:
        check_config(cfg)
    message = str(err.value)
    assert "\n" not in message and key in message, message


def test_relations_between_keys_are_checked():
    for override, named in (("velocity.v_min=5.0", "velocity.v_min"), ("design.bo.budget=2", "design.bo.budget"),
                            ("env.domain_rand.added_mass_range=[2.0,1.0]", "env.domain_rand.added_mass_range"),
                            ("payload.required=[stand,walk_0.5]", "payload.required")):
        with pytest.raises(ConfigError, match=re.escape(named)):
            check_config(_compose("preset=tiny", override))
    check_config(_compose("preset=tiny"))  # the presets themselves pass
    check_config(_compose("preset=paper"))


@pytest.mark.parametrize("override,named", [
    ("env.num_envs=0", "env.num_envs = 0"), ("train.max_iterations=-5", "train.max_iterations = -5"),
    ("payload.mass_step=0", "payload.mass_step = 0"), ("velocity.v_step=0", "velocity.v_step = 0"),
    ("rollout.masses=[-1.0]", "rollout.masses = [-1.0]"),
])
def test_a_stage_refuses_an_out_of_range_value_in_one_line_before_reading_inputs(tmp_path, override, named):
    # the run directory is empty: a stage that looked for its inputs first would name a missing file instead
    proc = subprocess.run([sys.executable, "-m", "legged_design.stages.payload", "preset=tiny",
                           f"run_dir={tmp_path}", override], capture_output=True, text=True, cwd=ROOT, check=False)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and named in lines[0], proc.stderr


#: Schema nodes handed whole to a library, which reads their keys itself: rsl_rl's runner configuration
#: (``legged_design.rl.runner_config``).
HANDED_WHOLE = ("train.algorithm.", "train.actor.", "train.critic.")


def _reads(name: str, sources: str) -> bool:
    return re.search(rf"\.{re.escape(name)}\b|[\"']{re.escape(name)}[\"']", sources) is not None


def test_every_schema_key_is_read_somewhere_outside_the_schema():
    sources = "\n".join(p.read_text() for p in PACKAGE.rglob("*.py") if "config" not in p.relative_to(PACKAGE).parts)

    def leaves(cls: type, prefix: str = "") -> list[str]:
        out = []
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            tp = hints[f.name]
            out += leaves(tp, f"{prefix}{f.name}.") if dataclasses.is_dataclass(tp) else [f"{prefix}{f.name}"]
        return out

    unread = [k for k in leaves(Config) if k not in ("name", "preset") and not k.startswith(HANDED_WHOLE)
              and not _reads(k.rsplit(".", 1)[-1], sources)]
    assert not unread, f"schema keys that nothing reads (delete them): {unread}"
    assert not _reads("a_key_nobody_reads", sources)


#: Facts of the schema and robot.yaml that must not be copied as literals: Bolt's motor limit [N·m], the design
#: mass [kg] and the fall bound of the evaluation protocols.
SCHEMA_FACTS = (2.7, 3.0, 0.05)


def schema_fact_literals(path: Path) -> list[int]:
    """Lines of ``path`` with a float literal equal to a schema fact, outside module-level UPPER_CASE constants
    (a named constant of a module states its own fact)."""
    tree = ast.parse(path.read_text())
    named: set[int] = set()
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) \
            else []
        value = getattr(node, "value", None)
        if targets and value is not None and all(isinstance(t, ast.Name) and t.id.isupper() for t in targets):
            named |= {id(n) for n in ast.walk(value)}
    return [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Constant) and type(n.value) is float
            and any(math.isclose(n.value, f) for f in SCHEMA_FACTS) and id(n) not in named]


def test_no_schema_fact_is_copied_as_a_literal_in_the_package(tmp_path):
    hits = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] in ("config", "_bundled"):
            continue
        hits += [f"{rel}:{line}" for line in schema_fact_literals(path)]
    assert not hits, f"literal copies of 2.7 / 3.0 / 0.05 (read them from the configuration): {hits}"
    probe = tmp_path / "probe.py"
    probe.write_text("LIMIT = 2.7\n\ndef f(x):\n    return x <= 0.05\n")
    assert schema_fact_literals(probe) == [4]


def test_a_saved_configuration_missing_a_key_is_filled_and_named(tmp_path, capsys):
    cfg = _compose("preset=tiny")
    saved = OmegaConf.to_container(cfg, resolve=True)
    del saved["env"]["commands"]["turning_fraction"]
    saved["design"]["dense_points"] = 65536  # a key an older version had
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(saved))
    loaded = load_saved_config(path)
    line = capsys.readouterr().out
    assert "env.commands.turning_fraction" in line and "design.dense_points" in line
    assert loaded.env.commands.turning_fraction == OmegaConf.structured(Config).env.commands.turning_fraction
    assert "dense_points" not in loaded.design


def test_the_env_refuses_an_incomplete_untyped_configuration():
    from legged_design.envs.legged_env import LeggedEnv

    cfg = OmegaConf.create(OmegaConf.to_container(_compose("preset=tiny"), resolve=True))
    del cfg.env.domain_rand["added_mass_curriculum_mode"]
    with pytest.raises(ConfigError, match="env.domain_rand.added_mass_curriculum_mode"):
        LeggedEnv(cfg, num_envs=2)


def test_check_values_walks_plain_dataclasses_too():
    from legged_design.config.evaluation import VelocityConfig

    with pytest.raises(ConfigError, match="velocity.v_step = -1"):
        check_values(VelocityConfig(v_step=-1.0), VelocityConfig, "velocity.")
