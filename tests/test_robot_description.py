"""Robot descriptions: every bundled robot and the synthetic test robot load and pass the MJCF checks, and each
kind of bad description is one line naming the field and the fix (``make check-robot``)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from legged_design.robots.description import RobotDescriptionError, bundled_robots, load_robot

STRIDER = Path(__file__).parent / "robots" / "strider"
#: Every description the tests run: the bundled robots and the synthetic one kept in tests/.
ROBOTS = [*bundled_robots(), str(STRIDER / "robot.yaml")]


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_robot_passes_its_own_checks_and_its_mirror_is_an_involution(robot):
    desc = load_robot(robot, check_model=True)
    q = np.random.default_rng(0).normal(size=(3, desc.num_joints))
    np.testing.assert_allclose(desc.mirror_joints(desc.mirror_joints(q)), q)
    feet = np.arange(desc.num_feet)
    np.testing.assert_array_equal(desc.mirror_feet(desc.mirror_feet(feet)), feet)
    covered = sorted(i for g in desc.spring_groups for i in g.indices)
    assert covered == sorted(set(covered)) and set(covered) <= set(range(desc.num_joints))
    assert desc.num_design_params == 2 * len(desc.spring_groups)
    assert desc.torque_limits.shape == (desc.num_joints,) and np.all(desc.torque_limits > 0)


def test_the_synthetic_robots_groups_have_the_signs_of_their_rules():
    desc = load_robot(STRIDER / "robot.yaml")
    groups = {g.name: g for g in desc.spring_groups}
    assert groups["tail"].joints == ("tail",) and groups["tail"].signs == (1.0,)
    assert groups["knees"].first == "R_knee"  # q0 is the first member's, whatever its side
    assert desc.joint_names.index("L_hip") == 2  # not the MJCF tree order: the actuator order
    np.testing.assert_allclose(desc.torque_limits, [2.0, 6.0, 6.0, 6.0, 6.0])


def test_a_mirror_rule_over_four_joints_gives_copies_and_mirror_images(tmp_path):
    """Abduction tied front to hind on a quadruped-like joint set: the hind left copies the front left (+1), the
    right joints are mirror images with the pair's sign."""
    bolt = Path(load_robot("bolt").yaml_path)
    text = bolt.read_text().replace(
        "  hip_roll: {joints: [FL_HAA, FR_HAA], rule: mirror}\n  hip_pitch: {joints: [FL_HFE, FR_HFE], rule: mirror}",
        "  legs: {joints: [FL_HAA, FR_HAA, FL_HFE, FR_HFE], rule: mirror}")
    desc = _write(tmp_path, text, bolt)
    legs = {g.name: g for g in desc.spring_groups}["legs"]
    assert legs.signs == (1.0, -1.0, 1.0, 1.0)


def _write(tmp_path: Path, text: str, source: Path, mjcf_edit: tuple[str, str] | None = None):
    folder = tmp_path / "robot"
    shutil.copytree(source.parent, folder)
    (folder / "robot.yaml").write_text(text)
    if mjcf_edit is not None:
        xml = next(folder.glob("*.xml"))
        assert mjcf_edit[0] in xml.read_text()
        xml.write_text(xml.read_text().replace(*mjcf_edit))
    return load_robot(folder / "robot.yaml", check_model=True)


BOLT_YAML = Path(__file__).resolve().parents[1] / "resources" / "robots" / "bolt" / "robot.yaml"

BAD = {
    "misspelt joint": (("FL_KFE, FR_HAA", "FL_KNEE, FR_HAA"), None, r"joints: 'FL_KNEE' is not a joint of bolt.xml"),
    "mirror pair of different joint types": (
        None, ('<joint name="FR_KFE"', '<joint name="FR_KFE" type="slide"'),
        r"mirror.joints: FL_KFE and FR_KFE are joints of different types"),
    "mirror sign against the axes": (("[FL_HAA, FR_HAA, -1]", "[FL_HAA, FR_HAA, 1]"), None,
                                     r"mirror.joints: the pair FL_HAA/FR_HAA has sign \+1 but their axes say -1"),
    "spring group on an unactuated joint": (("knee: {joints: [FL_KFE, FR_KFE]", "knee: {joints: [FL_ANKLE, FR_KFE]"),
                                            None, r"spring_groups.knee: 'FL_ANKLE' is not an actuated joint"),
    "foot without a contact sensor": (("contact_sensor: FR_foot_contact, ", ""), None,
                                      r"feet\[1\] \(FR\): has no contact_sensor"),
    "foot sensor missing in the MJCF": (("contact_sensor: FR_foot_contact", "contact_sensor: FR_toe_contact"), None,
                                        r"feet: FR: contact_sensor 'FR_toe_contact' is not a sensor of bolt.xml"),
    "gait offsets of the wrong length": (("phase_offsets: {FL: 0.0, FR: 0.5}", "phase_offsets: [0.0, 0.5, 0.25]"),
                                         None, r"gait.phase_offsets: has 3 entries for 2 feet"),
    "a non-positive torque limit": (("torque_limit: 2.7 ", "torque_limit: 0.0 "), None,
                                    r"actuators.all.torque_limit: must be positive"),
    "a joint no motor drives": (("joints: [HAA, HFE, KFE]", "joints: [HAA, HFE]"), None,
                                r"actuators: no motor group drives joint\(s\) \['FL_KFE', 'FR_KFE'\]"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_description_is_one_line_naming_the_field(tmp_path, case):
    yaml_edit, mjcf_edit, message = BAD[case]
    text = BOLT_YAML.read_text()
    if yaml_edit is not None:
        assert yaml_edit[0] in text
        text = text.replace(*yaml_edit)
    with pytest.raises(RobotDescriptionError, match=message) as err:
        _write(tmp_path, text, BOLT_YAML, mjcf_edit)
    assert "\n" not in str(err.value)


def test_check_robot_exits_2_with_one_line_and_names_the_robots_for_an_unknown_name(tmp_path):
    folder = tmp_path / "robot"
    shutil.copytree(BOLT_YAML.parent, folder)
    (folder / "robot.yaml").write_text(BOLT_YAML.read_text().replace("[FL_HAA, FR_HAA, -1]", "[FL_HAA, FR_KFE, -1]"))
    for args, expected in (([f"robot.path={folder}"], "mirror.joints: joint FR_KFE is in two pairs"),
                           (["robot=nonexistent"], "valid: bolt")):
        out = subprocess.run([sys.executable, "-m", "legged_design.stages.check_robot", *args],
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 2, out.stderr
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and expected in lines[0] and "Traceback" not in out.stderr, out.stderr
    good = subprocess.run([sys.executable, "-m", "legged_design.stages.check_robot", f"robot.path={STRIDER}"],
                          capture_output=True, text=True, timeout=300)
    assert good.returncode == 0 and "3 spring groups, 6 design parameters" in good.stdout, good.stderr


def test_a_robot_conf_without_its_task_sizes_names_the_first_unset_key_in_one_line(tmp_path):
    """The schema leaves the robot's design mass, payload grid and judged commands unset: a conf that forgets them
    fails at composition, before any stage reads an input, naming the key and where it is set."""
    conf = tmp_path / "conf" / "robot"
    conf.mkdir(parents=True)
    (conf / "bare.yaml").write_text(f"# @package _global_\nrobot: {{path: {STRIDER}}}\n")
    out = subprocess.run([sys.executable, "-m", "legged_design.stages.statics", f"hydra.searchpath=[file://{conf.parent}]",
                          "robot=bare", f"run_dir={tmp_path / 'run'}"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    assert "payload.commands is not set" in lines[0] and "retrain.design_mass" in lines[0], lines[0]
    assert "conf/robot/<name>.yaml" in lines[0]
