"""Which run directories the evaluation and report stages gather (``run_set``), and its check at composition.

By default the stages read the retraining runs of the configuration's own run directory (``run_dir``:
``retrain.variants`` × ``retrain.seeds``). With ``run_set.dirs`` they gather every retraining run that the listed
run directories hold (a sweep writes one run directory per job), seed × variant and design mass, after checking
that the jobs were made by the same code and the same configuration (:mod:`legged_design.analysis.run_set`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from legged_design.errors import ConfigError

#: What a member's provenance states beside its configuration, the names ``run_set.allow_differences`` accepts:
#: the commit, the uncommitted changes to tracked files, the PEA design file at one design mass, and a member
#: without a provenance record at all.
PROVENANCE_KEYS: tuple[str, ...] = ("commit", "worktree", "design", "provenance")


@dataclass
class RunSetConfig:
    """The run directories the velocity, payload, COT and report stages gather."""

    dirs: Any = field(default_factory=list)
    """Run directories or glob patterns, one string or a list (``runs/paper_sweep/*``,
    ``[runs/a,runs/b]``); a pattern keeps the directories it matches that hold a ``retrain/`` folder. Empty: the
    one run directory ``run_dir`` and its runs of ``retrain.variants`` × ``retrain.seeds``."""
    allow_differences: list[str] = field(default_factory=list)
    """What the members may differ in beyond the swept keys: entries of ``commit``, ``worktree``, ``design``,
    ``provenance`` (members without a record join unchecked) or dotted configuration keys (a key, or a whole
    section such as ``velocity``)."""


def run_set_patterns(dirs: Any) -> list[str]:
    """``run_set.dirs`` as a list of strings (one string is one entry); a value of another type, or an empty
    entry, raises :class:`ConfigError`."""
    from omegaconf import OmegaConf

    if OmegaConf.is_config(dirs):
        dirs = OmegaConf.to_container(dirs, resolve=True)
    entries = [dirs] if isinstance(dirs, str) else dirs
    if not isinstance(entries, list | tuple) or not all(isinstance(d, str) and d.strip() for d in entries):
        raise ConfigError(f"run_set.dirs = {dirs!r} must be a run directory, a glob or a list of them "
                          "(run_set.dirs='runs/sweep/*' or run_set.dirs=[runs/a,runs/b])")
    return [str(d) for d in entries]


def check_run_set(cfg: Any) -> None:
    """``run_set`` of a composed configuration: every entry of ``dirs`` names an existing run directory or a
    glob matching at least one (:func:`legged_design.paths.expand_run_dirs`), and every entry of
    ``allow_differences`` is a provenance key or a key of the configuration. Raises :class:`ConfigError`."""
    from omegaconf import OmegaConf

    from legged_design.paths import expand_run_dirs

    node = cfg.run_set
    expand_run_dirs(run_set_patterns(node.dirs))
    allowed = OmegaConf.to_container(node.allow_differences, resolve=True) \
        if OmegaConf.is_config(node.allow_differences) else list(node.allow_differences)
    for entry in allowed:
        if entry in PROVENANCE_KEYS:
            continue
        if not isinstance(entry, str) or OmegaConf.select(cfg, entry, default=_ABSENT) is _ABSENT:
            raise ConfigError(f"run_set.allow_differences entry {entry!r} is neither a provenance key "
                              f"({', '.join(PROVENANCE_KEYS)}) nor a configuration key; fix its spelling")


_ABSENT = object()
