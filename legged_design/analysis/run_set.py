"""Run sets: the retraining runs of several run directories gathered for one evaluation, after a provenance check.

A sweep writes one run directory per job (``-m hydra/launcher=slurm_gpu 'retrain.seeds=[0],[1]'
'retrain.variants=[pea],[baseline]' retrain.design_mass=1,3 run_dir=runs/sweep/...``). With ``run_set.dirs`` the
velocity, payload, COT and report stages read them all (:func:`gather_run_set`): every finished retraining run
(``retrain/<variant>_s<seed>/`` with its ``summary.json``) of every member directory, grouped by the design mass
its ``config.yaml`` records. Each group is tabulated as one run directory's runs are, and must hold every variant
at every seed it has (the comparisons pair seed s of PEA with seed s of each no-spring variant); two runs of one
variant, seed and design mass are refused. Without ``run_set.dirs`` the set is the configuration's own run
directory with its runs of ``retrain.variants`` × ``retrain.seeds`` at ``retrain.design_mass``.

**Provenance.** The retrain stage writes ``provenance.json`` beside each run's policy (:func:`record_provenance`):
the commit of the checkout the package ran from, a digest of its uncommitted changes to tracked files
(``worktree``), the job's configuration less the keys a sweep varies (:data:`SWEPT_KEYS`) with its SHA-256, the
swept values, the SHA-256 of the PEA run's design file, and the SHA-256 of the newest checkpoint it describes
(training the run on outside the retrain stage leaves the record stale, which counts as no record). Gathering
compares every member with the first (:func:`provenance_differences`): configuration keys, commit and worktree,
and within a design mass the PEA design files. A difference is an error naming both runs and the first differing
key; ``run_set.allow_differences`` lists what may differ. Only the sections that shape the trained policies are
compared (:data:`TRAINING_SECTIONS`): the evaluation protocols are the composing configuration's. In the default
set of one run directory, which grows over time (a pipeline, then more seeds), runs of other commits are reported
(``commits``), not refused. A member without a record is an error in a set of
several run directories (``allow_differences=[provenance]`` gathers it unchecked) and a printed warning in a set
of one, whose runs predate the record or were made by its own pipeline.

**Output.** The results go to the composing configuration's run directory: ``eval/<stage>.json`` when the set
has one design mass, ``by_design_mass/mass_<m>/eval/<stage>.json`` per design mass when it has several (the same
structure per file, so the report's sections read them unchanged); each result carries ``run_set``, the members
and the provenance check (:meth:`RunSet.record`), and ``eval/run_set.json`` indexes the groups
(:meth:`RunSet.write_index`). The sweeps of each policy stay cached beside it in its own run directory.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from legged_design.config.run_set import run_set_patterns
from legged_design.errors import InputError
from legged_design.jsonio import to_builtin, write_json
from legged_design.paths import PROVENANCE_FILE, RunPaths, expand_run_dirs, retrain_theta_file

#: Keys a sweep of retraining jobs varies: the name and directory of each job, its seeds, variants and design
#: mass (with the design file that goes with it) and the run set itself. Every other key must agree.
SWEPT_KEYS: tuple[str, ...] = ("name", "run_dir", "seed", "retrain.seeds", "retrain.variants", "retrain.design_mass",
                               "retrain.theta_file", "run_set")

#: The sections of a job's configuration that shape its trained policies (the simulation, the environment and its
#: rewards, the controller, PPO, the retraining recipe and the checkpoint selection with the task it judges by);
#: the evaluation protocols are the composing configuration's and need not agree across the jobs.
TRAINING_SECTIONS: tuple[str, ...] = ("robot", "sim", "env", "control", "rewards", "train", "selection", "task",
                                      "retrain", "seed")

#: Keys of those sections that change how fast a job runs, not what it trains.
RUNTIME_KEYS: tuple[str, ...] = ("train.torch_threads", "env.num_threads", "train.resume")

#: The variant with the spring, whose design file the members at one design mass must share.
_PEA = "pea"


class RunSetError(InputError, ValueError):
    """The runs of a run set cannot be tabulated together (the message names the runs and the fix)."""


# ------------------------------------------------------------------------------------------------ provenance
def _git(root: Path, *args: str) -> str | None:
    try:
        proc = subprocess.run(["git", "-C", str(root), *args], capture_output=True, timeout=60, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return proc.stdout.decode("utf-8", "replace") if proc.returncode == 0 else None


def source_state(root: Path | None = None) -> dict[str, str | None]:
    """The code a job runs: ``commit`` (the HEAD of the git checkout at ``root``, by default the one the package
    is imported from) and ``worktree`` (``clean``, or ``modified:`` and the SHA-256 of ``git diff HEAD``, the
    uncommitted changes to tracked files); both None outside a checkout of the package (an installed copy)."""
    if root is None:
        import legged_design

        root = Path(legged_design.__file__).resolve().parent.parent
    top = _git(root, "rev-parse", "--show-toplevel")
    commit = _git(root, "rev-parse", "HEAD")
    if top is None or commit is None or Path(top.strip()).resolve() != Path(root).resolve():
        return {"commit": None, "worktree": None}
    diff = _git(root, "diff", "HEAD", "--no-ext-diff", "--no-color", "--binary")
    if diff is None:
        worktree = None
    elif diff:
        worktree = "modified:" + hashlib.sha256(diff.encode()).hexdigest()[:16]
    else:
        worktree = "clean"
    return {"commit": commit.strip(), "worktree": worktree}


def shared_config(cfg: Any) -> dict[str, Any]:
    """The job's :data:`TRAINING_SECTIONS` as plain data, less :data:`SWEPT_KEYS` and :data:`RUNTIME_KEYS`: what
    every member of a run set must agree on. Interpolations stay as written, so that a key following a swept one
    agrees across the jobs, while a value set in its place differs."""
    from omegaconf import OmegaConf

    plain = OmegaConf.to_container(cfg, resolve=False) if OmegaConf.is_config(cfg) else dict(cfg)
    plain = json.loads(json.dumps({k: v for k, v in plain.items() if k in TRAINING_SECTIONS}, default=to_builtin))
    for key in (*SWEPT_KEYS, *RUNTIME_KEYS):
        *parents, leaf = key.split(".")
        node = plain
        for p in parents:
            node = node.get(p, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict):
            node.pop(leaf, None)
    return plain


def digest(data: Any) -> str:
    """SHA-256 of ``data`` as canonical JSON (sorted keys)."""
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=to_builtin).encode()).hexdigest()


def _file_sha256(path: Path) -> str:
    from legged_design.analysis.sweep_cache import file_sha256

    return file_sha256(path)


def provenance_record(cfg: Any, variant: str, seed: int, train_dir: Path,
                      source: Mapping[str, str | None]) -> dict[str, Any]:
    """The provenance of the retraining run ``<variant>_s<seed>`` in ``train_dir``, made by the job configured
    ``cfg`` from the code ``source`` (:func:`source_state`)."""
    from legged_design.rl import last_checkpoint

    config = shared_config(cfg)
    design = retrain_theta_file(cfg) if variant == _PEA else None
    checkpoint = last_checkpoint(train_dir)
    return {
        "commit": source.get("commit"),
        "worktree": source.get("worktree"),
        "config_sha256": digest(config),
        "swept": {"variant": str(variant), "seed": int(seed), "design_mass": float(cfg.retrain.design_mass),
                  "run_dir": str(cfg.run_dir), "name": str(cfg.name)},
        "design_file": str(Path(design).resolve()) if design is not None else None,
        "design_sha256": _file_sha256(Path(design)) if design is not None and Path(design).is_file() else None,
        "checkpoint": checkpoint.name if checkpoint is not None else None,
        "checkpoint_sha256": _file_sha256(checkpoint) if checkpoint is not None else None,
        "recorded": time.strftime("%Y-%m-%d %H:%M:%S"),
        "config": config,
    }


def record_provenance(cfg: Any, variant: str, seed: int, train_dir: Path,
                      source: Mapping[str, str | None]) -> Path:
    """Write ``<train_dir>/provenance.json`` (:func:`provenance_record`) after the retraining run trained. A
    record made for the same newest checkpoint is kept: a rerun that had nothing left to train does not claim
    the run for the code and configuration of the rerun."""
    path = Path(train_dir) / PROVENANCE_FILE
    record = provenance_record(cfg, variant, seed, Path(train_dir), source)
    if path.is_file():
        try:
            kept = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            kept = None
        if isinstance(kept, dict) and kept.get("checkpoint_sha256") == record["checkpoint_sha256"] \
                and record["checkpoint_sha256"] is not None:
            return path
    return write_json(path, record)


def read_provenance(train_dir: Path) -> tuple[dict[str, Any] | None, str | None]:
    """The provenance record of a retraining run and None, or None and why there is none (no file, unreadable,
    or recorded for another checkpoint than the run's newest)."""
    from legged_design.rl import last_checkpoint

    path = Path(train_dir) / PROVENANCE_FILE
    if not path.is_file():
        return None, f"no {PROVENANCE_FILE}"
    try:
        record = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None, f"{PROVENANCE_FILE} is not readable JSON"
    if not isinstance(record, dict) or "config" not in record:
        return None, f"{PROVENANCE_FILE} is not a provenance record"
    checkpoint = last_checkpoint(train_dir)
    if checkpoint is not None and record.get("checkpoint_sha256") != _file_sha256(checkpoint):
        return None, f"{PROVENANCE_FILE} was recorded for another checkpoint than {checkpoint.name}"
    return record, None


def _leaves(node: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(node, dict) and node:
        out: dict[str, Any] = {}
        for k, v in node.items():
            out |= _leaves(v, f"{prefix}{k}.")
        return out
    return {prefix[:-1]: node}


def _allowed(key: str, allow: Iterable[str]) -> bool:
    return any(key == a or key.startswith(f"{a}.") for a in allow)


_ABSENT = "(absent)"


def provenance_differences(a: Mapping[str, Any], b: Mapping[str, Any],
                           allow: Sequence[str] = ()) -> list[tuple[str, Any, Any]]:
    """``(key, value in a, value in b)`` for every configuration key (dotted), then ``commit`` and ``worktree``,
    in which two provenance records differ, less the keys of ``allow`` (a key, or a section and all below it)."""
    left, right = _leaves(a.get("config", {})), _leaves(b.get("config", {}))
    out = [(k, left.get(k, _ABSENT), right.get(k, _ABSENT)) for k in sorted(left.keys() | right.keys())
           if left.get(k, _ABSENT) != right.get(k, _ABSENT) and not _allowed(k, allow)]
    out += [(k, a.get(k), b.get(k)) for k in ("commit", "worktree") if a.get(k) != b.get(k) and k not in allow]
    return out


def _shown(value: Any, width: int = 40) -> str:
    text = json.dumps(value, default=to_builtin) if not isinstance(value, str) else value
    return text if len(text) <= width else text[:width - 3] + "..."


# ------------------------------------------------------------------------------------------------ the set
@dataclass(frozen=True)
class Member:
    """One retraining run of a run set."""

    run_dir: Path
    """The run directory (one job of a sweep) that holds it."""
    variant: str
    seed: int
    design_mass: float
    provenance: dict[str, Any] | None = field(default=None, compare=False)
    """Its record (:func:`read_provenance`), None without one."""
    unrecorded: str | None = None
    """Why it has no record (None when it has one)."""

    @property
    def name(self) -> str:
        return f"{self.variant}_s{self.seed}"

    @property
    def path(self) -> Path:
        return RunPaths(self.run_dir).retrain(self.variant, self.seed)

    def record(self) -> dict[str, Any]:
        """What a result file keeps of the member: where it is, what it is, its provenance less the
        configuration (its SHA-256 stands for it)."""
        p = self.provenance
        kept = None if p is None else {k: p.get(k) for k in ("commit", "worktree", "config_sha256", "design_sha256",
                                                            "checkpoint", "checkpoint_sha256", "recorded")}
        return {"name": self.name, "variant": self.variant, "seed": self.seed, "design_mass": self.design_mass,
                "run_dir": str(self.run_dir), "path": str(self.path), "provenance": kept,
                "unrecorded": self.unrecorded}


@dataclass(frozen=True)
class RunGroup:
    """The members at one design mass: tabulated as the runs of one run directory."""

    design_mass: float
    members: tuple[Member, ...]
    variants: tuple[str, ...]
    seeds: tuple[int, ...]

    @property
    def runs(self) -> dict[str, Path]:
        """``<variant>_s<seed>`` -> its directory, variants in order, then seeds: what the analyses take."""
        by_name = {m.name: m.path for m in self.members}
        return {f"{v}_s{s}": by_name[f"{v}_s{s}"] for v in self.variants for s in self.seeds}

    def config(self, cfg: Any) -> Any:
        """``cfg`` at the group's design mass (``retrain.design_mass``): the protocols that follow it
        (``velocity.masses`` ends at it) measure the group as a run directory at that mass is measured."""
        import copy

        c = copy.deepcopy(cfg)
        c.retrain.design_mass = float(self.design_mass)
        return c

    def base_policy_dir(self) -> Path | None:
        """The run directory of the policy every member fine-tuned from (``train.init_checkpoint`` of their
        ``config.yaml``; its selected checkpoint is that file): the reference row of the comparisons. None when the
        members trained from scratch, from different policies, or the policy is gone."""
        from omegaconf import OmegaConf

        starts = set()
        for m in self.members:
            saved = m.path / "config.yaml"
            node = OmegaConf.load(saved) if saved.is_file() else None
            start = OmegaConf.select(node, "train.init_checkpoint", default=None) if node is not None else None
            starts.add(str(start) if start else None)
        if len(starts) != 1 or None in starts:
            return None
        start = Path(starts.pop())
        return start.parent if start.is_file() else None

    def sweep(self, stage: str, measure: Callable[[Path], dict[str, Any]]) -> dict[str, dict[str, Any]]:
        """``measure`` of every run of the group, by run name, each announced as ``[<stage>] <run dir>``."""
        runs = {}
        for name, d in self.runs.items():
            print(f"[{stage}] {d}")
            runs[name] = measure(d)
        return runs

    def headline(self) -> dict[str, Any] | None:
        """The headline no-spring variant of the group, chosen on its runs' selection episodes
        (:func:`legged_design.analysis.selection.headline_no_spring`)."""
        from legged_design.analysis.selection import headline_no_spring

        return headline_no_spring(self.runs, list(self.variants), list(self.seeds))


@dataclass(frozen=True)
class RunSet:
    """The retraining runs an evaluation stage tabulates, by design mass, and where its results go."""

    out: RunPaths
    """The composing configuration's run directory."""
    dirs: tuple[Path, ...]
    groups: tuple[RunGroup, ...]
    check: dict[str, Any]
    """The provenance check (:func:`check_provenance`)."""
    configured: bool
    """False: the default set, ``run_dir`` alone with ``retrain.variants`` × ``retrain.seeds``."""

    def eval_dir(self, group: RunGroup) -> Path:
        """Where the results of ``group`` go: ``eval/`` for a set of one design mass, else
        ``by_design_mass/mass_<m>/eval/``."""
        return self.out.eval if len(self.groups) == 1 else self.out.design_mass_group(group.design_mass).eval

    def record(self, group: RunGroup) -> dict[str, Any]:
        """``run_set`` of a result file: the member directories, the group's design mass and members, every
        design mass of the set, and the provenance check."""
        return {"dirs": [str(d) for d in self.dirs], "configured": self.configured,
                "design_mass": group.design_mass, "design_masses": [g.design_mass for g in self.groups],
                "variants": list(group.variants), "seeds": list(group.seeds),
                "members": [m.record() for m in group.members], "provenance": self.check}

    def write_index(self) -> Path:
        """``eval/run_set.json``: the groups with their result directories (relative to the run directory) and
        members, and the provenance check."""
        groups = [{"design_mass": g.design_mass, "eval_dir": str(self.eval_dir(g).relative_to(self.out.root)),
                   "variants": list(g.variants), "seeds": list(g.seeds),
                   "members": [m.record() for m in g.members]} for g in self.groups]
        return write_json(self.out.run_set_index, {"dirs": [str(d) for d in self.dirs], "configured": self.configured,
                                                   "groups": groups, "provenance": self.check})

    def result(self, per_group: Mapping[float, dict[str, Any]]) -> dict[str, Any]:
        """What an evaluation stage returns: the one group's result, or ``{"by_design_mass": {str(mass): result}}``
        when the set spans several design masses."""
        if len(self.groups) == 1:
            return per_group[self.groups[0].design_mass]
        return {"by_design_mass": {str(m): r for m, r in per_group.items()}}

    def evaluate(self, stage: str,
                 evaluate_group: Callable[[RunGroup, Path], tuple[dict[str, Any], list[str]]]) -> dict[str, Any]:
        """Run one evaluation stage over the set. For each group, ``evaluate_group(group, eval_dir)`` gives its
        result (figures written into ``eval_dir``) and the summary lines to print; the result gets the group's
        ``run_set`` record and goes to ``<eval_dir>/<stage>.json``, the lines are printed (tagged with the design
        mass when the set spans several). Then the index is written; returns :meth:`result`."""
        results = {}
        for group in self.groups:
            out = self.eval_dir(group)
            result, lines = evaluate_group(group, out)
            result["run_set"] = self.record(group)
            write_json(out / f"{stage}.json", result)
            for line in lines:
                print(line if len(self.groups) == 1 else f"{line} [design mass {group.design_mass:g} kg]")
            results[group.design_mass] = result
        self.write_index()
        return self.result(results)


def _finished(member_dir: Path) -> bool:
    return (member_dir / "summary.json").is_file()


def _design_mass_of(member_dir: Path) -> float:
    from omegaconf import OmegaConf

    path = member_dir / "config.yaml"
    if not path.is_file():
        raise RunSetError(f"run set: {member_dir} has no config.yaml to read its design mass from; retrain it, or "
                          "leave its run directory out of run_set.dirs")
    return float(OmegaConf.load(path).retrain.design_mass)


def _members_of(run_dir: Path) -> list[Member]:
    from legged_design.config.train import VARIANTS

    members = []
    for variant, seed, d in RunPaths(run_dir).retrain_dirs():
        if variant not in VARIANTS:
            continue
        if not _finished(d):
            raise RunSetError(f"run set: {d} has no summary.json (unfinished or failed); let it finish, or leave its "
                              "run directory out of run_set.dirs")
        record, why = read_provenance(d)
        members.append(Member(run_dir, variant, seed, _design_mass_of(d), record, why))
    if not members:
        raise RunSetError(f"run set: {run_dir} holds no retraining run (retrain/<variant>_s<seed>/ of "
                          f"{', '.join(VARIANTS)}); leave it out of run_set.dirs")
    return members


def _default_members(cfg: Any) -> list[Member]:
    root = Path(str(cfg.run_dir))
    out = []
    for v in cfg.retrain.variants:
        for s in cfg.retrain.seeds:
            record, why = read_provenance(RunPaths(root).retrain(str(v), int(s)))
            out.append(Member(root, str(v), int(s), float(cfg.retrain.design_mass), record, why))
    return out


def check_provenance(members: Sequence[Member], allow: Sequence[str], strict: bool) -> dict[str, Any]:
    """Compare the members' provenance (the module docstring); raise :class:`RunSetError` naming the first two
    runs that differ and the key, or (with ``strict``) the first member without a record. Returns what the
    result files keep: the reference member, the commit, worktree and configuration SHA-256 they share, what was
    allowed to differ, the members without a record."""
    recorded = [m for m in members if m.provenance is not None]
    missing = [m for m in members if m.provenance is None]
    if missing and strict and "provenance" not in allow:
        more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
        raise RunSetError(f"run set: {missing[0].path} has no provenance ({missing[0].unrecorded}){more}; retrain "
                          "it with the retrain stage, which records it, or set "
                          "run_set.allow_differences=[provenance] to gather it unchecked")
    if missing:
        print(f"[run_set] warning: {len(missing)} retraining run(s) without provenance, gathered unchecked: "
              + ", ".join(f"{m.path} ({m.unrecorded})" for m in missing))
    # one run directory grows over time (a pipeline, then more seeds): other code is reported there, not refused
    code = sorted({str(m.provenance.get("commit")) for m in recorded})  # type: ignore[union-attr]
    if not strict and len(code) > 1:
        print(f"[run_set] warning: the runs were retrained by {len(code)} commits ({', '.join(c[:10] for c in code)})")
    refuse_allow = list(allow) if strict else [*allow, "commit", "worktree"]
    for m in recorded[1:]:
        diffs = provenance_differences(recorded[0].provenance, m.provenance, refuse_allow)  # type: ignore[arg-type]
        if diffs:
            key, a, b = diffs[0]
            more = f" and {len(diffs) - 1} more key(s)" if len(diffs) > 1 else ""
            raise RunSetError(f"run set: {recorded[0].path} and {m.path} differ in {key} ({_shown(a)} vs "
                              f"{_shown(b)}){more}; make them agree, or add {key} to run_set.allow_differences")
    if "design" not in allow:
        designs: dict[float, Member] = {}
        for m in recorded:
            if m.variant != _PEA:
                continue
            first = designs.setdefault(m.design_mass, m)
            if first.provenance["design_sha256"] != m.provenance["design_sha256"]:  # type: ignore[index]
                raise RunSetError(f"run set: {first.path} and {m.path} differ in design (the PEA design file at "
                                  f"{m.design_mass:g} kg: {first.provenance['design_file']} vs "  # type: ignore[index]
                                  f"{m.provenance['design_file']}); make them agree, or add design to "  # type: ignore[index]
                                  "run_set.allow_differences")
    ref = recorded[0].provenance if recorded else {}
    return {"reference": str(recorded[0].path) if recorded else None, "commit": ref.get("commit"),
            "worktree": ref.get("worktree"), "config_sha256": ref.get("config_sha256"),
            "commits": code, "allowed_differences": list(allow), "unrecorded": [str(m.path) for m in missing],
            "checked": ["config", "commit", "worktree", "design"]}


def _group(members: Sequence[Member]) -> list[RunGroup]:
    from legged_design.config.train import VARIANTS

    groups = []
    for mass in sorted({m.design_mass for m in members}):
        at = [m for m in members if m.design_mass == mass]
        seen: dict[str, Member] = {}
        for m in at:
            if m.name in seen:
                raise RunSetError(f"run set: {seen[m.name].path} and {m.path} are both {m.variant} seed {m.seed} at "
                                  f"design mass {mass:g} kg; leave one of their run directories out of run_set.dirs")
            seen[m.name] = m
        variants = tuple(v for v in VARIANTS if any(m.variant == v for m in at))
        seeds = tuple(sorted({m.seed for m in at}))
        absent = [f"{v}_s{s}" for v in variants for s in seeds if f"{v}_s{s}" not in seen]
        if absent:
            have = "; ".join(f"{v}: seeds {sorted(m.seed for m in at if m.variant == v)}" for v in variants)
            raise RunSetError(f"run set at design mass {mass:g} kg lacks {', '.join(absent)} ({have}): every variant "
                              "needs every seed; add the run directories that hold them, or retrain them")
        ordered = tuple(seen[f"{v}_s{s}"] for v in variants for s in seeds)
        groups.append(RunGroup(float(mass), ordered, variants, seeds))
    return groups


def gather_run_set(cfg: Any) -> RunSet:
    """The run set of ``cfg`` (the module docstring): ``run_set.dirs`` expanded and gathered by design mass, or,
    without it, the retraining runs of ``run_dir``; provenance checked (:func:`check_provenance`). Raises
    :class:`RunSetError` (or a :class:`~legged_design.errors.ConfigError` for a directory or glob that does not
    exist) naming the runs and the fix."""
    from omegaconf import OmegaConf

    out = RunPaths.of(cfg)
    allow = [str(a) for a in (OmegaConf.to_container(cfg.run_set.allow_differences, resolve=True)
                              if OmegaConf.is_config(cfg.run_set.allow_differences)
                              else cfg.run_set.allow_differences)]
    patterns = run_set_patterns(cfg.run_set.dirs)
    if not patterns:
        members = _default_members(cfg)
        check = check_provenance(members, allow, strict=False)
        group = RunGroup(float(cfg.retrain.design_mass), tuple(members), tuple(str(v) for v in cfg.retrain.variants),
                         tuple(int(s) for s in cfg.retrain.seeds))
        return RunSet(out, (out.root,), (group,), check, configured=False)
    dirs = expand_run_dirs(patterns)
    members = [m for d in dirs for m in _members_of(d)]
    check = check_provenance(members, allow, strict=len(dirs) > 1)
    groups = _group(members)
    print(f"[run_set] {len(members)} retraining runs from {len(dirs)} run directories, design mass "
          + ", ".join(f"{g.design_mass:g} kg ({len(g.variants)} variants x {len(g.seeds)} seeds)" for g in groups))
    return RunSet(out, tuple(dirs), tuple(groups), check, configured=True)
