"""How long each pipeline stage took on this machine, and what that says about the time a pipeline has left.

Every finished stage of ``make pipeline`` adds its wall time to ``runs/.stage_times.json``, keyed by robot and
preset (``bolt/quick``); the newest time of a stage is the estimate of its next run. Before each stage the pipeline
prints where it is and the time the stages still to run took here last time (:func:`estimate_left`). ``runs/`` is
this machine's, so the estimates are this machine's: a new machine shows no estimate until one pipeline has run
there.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from legged_design.jsonio import write_json

#: The history file, beside the run directories.
HISTORY = ".stage_times.json"


def history_path(run_root: Path) -> Path:
    """The history of the machine whose ``runs/`` holds ``run_root`` (the parent of a run directory)."""
    return Path(run_root).parent / HISTORY


def load(path: Path) -> dict[str, dict[str, Any]]:
    """The history at ``path``; empty when there is none or it is unreadable (an estimate is no result)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def record(path: Path, key: str, stage: str, seconds: float, when: str) -> None:
    """Add ``stage``'s wall time under ``key`` (``robot/preset``); a history that cannot be written is left as it
    is (an estimate is no result)."""
    data = load(path)
    data.setdefault(key, {})[stage] = {"wall_time_s": float(seconds), "finished": when}
    try:
        write_json(path, data)
    except OSError as err:
        print(f"[pipeline] note: stage times not kept ({path}: {err.strerror or err})")


def estimate_left(history: dict[str, dict[str, Any]], key: str, stages: Sequence[str]) -> tuple[float, list[str]]:
    """(seconds the ``stages`` took last time under ``key``, the stages with no time yet)."""
    known = history.get(key, {})
    seconds = sum(float(known[s]["wall_time_s"]) for s in stages if s in known)
    return seconds, [s for s in stages if s not in known]


def describe(seconds: float, unknown: Sequence[str], key: str) -> str:
    """The estimate in words: ``about 52 min left (this machine's last bolt/quick times)``."""
    if unknown and seconds == 0.0:
        return f"no estimate yet (none of these {key} stages has finished on this machine)"
    text = f"about {seconds / 60:.0f} min left by this machine's last {key} stage times"
    return text + (f", not counting {', '.join(unknown)} (no time yet)" if unknown else "")
