"""Build hook: ship the top-level ``conf/`` and ``resources/`` inside the package (``legged_design/_bundled/``).

Everything else about the project is declared in ``pyproject.toml``.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
BUNDLED = ("conf", "resources")


class BuildPyWithData(build_py):
    """``build_py`` that also copies the configuration and robot models into the built package."""

    def run(self) -> None:
        super().run()
        if self.editable_mode:  # an editable install reads them from the repository itself
            return
        for name in BUNDLED:
            target = Path(self.build_lib) / "legged_design" / "_bundled" / name
            shutil.copytree(HERE / name, target, dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.log", "local"))


setup(cmdclass={"build_py": BuildPyWithData})
