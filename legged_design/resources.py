"""Where the bundled configuration (``conf/``) and robot models (``resources/robots/``) are found.

In the repository they sit at its top level. A built wheel carries copies inside the package
(``legged_design/_bundled/conf`` and ``legged_design/_bundled/resources``, put there by the build), so that an
installed copy runs the stages from any directory. The package copy wins when present.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
_BUNDLED = _PACKAGE / "_bundled"
_REPO = _PACKAGE.parent


def _find(name: str) -> Path:
    for root in (_BUNDLED, _REPO):
        if (root / name).is_dir():
            return root / name
    # neither copy exists: report the repository location, which is where a source checkout has it
    return _REPO / name


#: The ``conf/`` directory of Hydra YAML groups.
CONF_DIR: Path = _find("conf")
#: Directory holding the bundled robot models (``resources/robots/<name>/``).
ROBOTS_DIR: Path = _find("resources") / "robots"
