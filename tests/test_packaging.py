"""A wheel built from the repository carries the configuration and the robot: installed into another folder, it
composes a stage's configuration from any directory."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    pytest.importorskip("setuptools")
    # build from a copy of the sources, so that no stale build/ folder of the checkout leaks into the wheel
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md"):
        shutil.copy2(REPO / name, src / name)
    for name in ("legged_design", "conf", "resources"):
        shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "_bundled", "local"))
    wheels = tmp_path_factory.mktemp("wheels")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w",
                    str(wheels), str(src)], check=True, capture_output=True, text=True, timeout=600, cwd=src)
    (wheel,) = wheels.glob("legged_design-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "legged_design/_bundled/conf/config.yaml" in names
    assert "legged_design/_bundled/resources/robots/bolt/bolt.xml" in names
    target = tmp_path_factory.mktemp("site")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)],
                   check=True, capture_output=True, text=True, timeout=600)
    return target


def _python(target: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    # the installed copy first on the path; the dependencies come from this environment
    env = {"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin", "HOME": str(cwd)}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300, cwd=cwd, env=env)


def test_the_installed_wheel_finds_its_own_configuration_and_robot(installed, tmp_path):
    probe = _python(installed, tmp_path, "-c", "import legged_design.resources as r, legged_design as p; "
                    "print(p.__file__); print(r.CONF_DIR); print(r.ROBOTS_DIR)")
    assert probe.returncode == 0, probe.stderr
    package, conf, robots = probe.stdout.split()
    assert package.startswith(str(installed)) and conf.startswith(str(installed)) and robots.startswith(str(installed))


def test_the_installed_wheel_composes_a_stage_config_from_another_folder(installed, tmp_path):
    proc = _python(installed, tmp_path, "-m", "legged_design.stages.train", "--cfg", "job", "preset=tiny")
    assert proc.returncode == 0, proc.stderr
    assert "preset: tiny" in proc.stdout and "num_envs: 16" in proc.stdout
    robot = _python(installed, tmp_path, "-c", "from legged_design.robots.description import load_robot; "
                    "r = load_robot('bolt'); print(r.mjcf_path, r.num_joints)")
    assert robot.returncode == 0, robot.stderr
    assert robot.stdout.split() == [str(installed / "legged_design/_bundled/resources/robots/bolt/bolt.xml"), "6"]
