"""Run sets (legged_design.analysis.run_set) on hand-built run directories: which retraining runs are gathered
from several run directories or a glob and how they group by design mass, the provenance each run records and
how a difference, a missing record or an incomplete grid is refused in one line naming the runs, the config
check of ``run_set``, and the payload stage and the report over a set spanning two design masses."""

from __future__ import annotations

import functools
import json
import subprocess
from pathlib import Path
from typing import Any

import pytest
from conftest import compose_config, stage_error_line
from omegaconf import DictConfig

from legged_design.analysis.run_set import (
    RunSetError,
    gather_run_set,
    provenance_differences,
    read_provenance,
    record_provenance,
    shared_config,
    source_state,
)
from legged_design.config.schema import check_config, evaluation_protocol
from legged_design.errors import ConfigError
from legged_design.paths import RunPaths, expand_run_dirs, parse_retrain_name

SOURCE = {"commit": "c0ffee", "worktree": "clean"}
THETA = {"hip_roll": {"stiffness": 0.3, "rest_angle": 0.1}, "hip_pitch": {"stiffness": 1.2, "rest_angle": 0.7},
         "knee": {"stiffness": 1.8, "rest_angle": -1.4}}


def design_file(path: Path, stiffness: float = 1.8) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({**THETA, "knee": {"stiffness": stiffness, "rest_angle": -1.4}}))
    return path


@functools.cache
def _composed(extra: tuple[str, ...]) -> DictConfig:
    return compose_config(list(extra))


def job_cfg(run_dir: Path, mass: float, theta: Path, *extra: str) -> DictConfig:
    """The configuration of one retraining job of a sweep (its own run directory and design), as Hydra composes
    it with these overrides."""
    cfg = _composed(tuple(extra)).copy()
    cfg.run_dir, cfg.retrain.design_mass, cfg.retrain.theta_file = str(run_dir), float(mass), str(theta)
    return cfg


def make_run(run_dir: Path, variant: str, seed: int, mass: float, theta: Path, *extra: str,
             source: dict[str, Any] | None = None, record: bool = True, finished: bool = True,
             weights: bytes = b"weights") -> Path:
    """A retraining run as the retrain stage leaves it: config.yaml with its design mass, a checkpoint,
    summary.json (when finished) and provenance.json (when recorded)."""
    d = RunPaths(run_dir).retrain(variant, seed)
    d.mkdir(parents=True, exist_ok=True)
    (d / "config.yaml").write_text(f"retrain:\n  design_mass: {mass}\n")
    (d / "model_1.pt").write_bytes(weights)
    if finished:
        (d / "summary.json").write_text("{}")
    if record:
        record_provenance(job_cfg(run_dir, mass, theta, *extra), variant, seed, d, source or SOURCE)
    return d


def sweep_cfg(out: Path, *overrides: str) -> DictConfig:
    cfg = compose_config([f"run_dir={out}", *overrides])
    check_config(cfg)
    return cfg


@pytest.fixture
def theta(tmp_path) -> Path:
    return design_file(tmp_path / "design" / "theta.json")


def test_retraining_run_names_parse_to_variant_and_seed():
    assert parse_retrain_name("pea_s2") == ("pea", 2)
    assert parse_retrain_name("baseline_levels_s10") == ("baseline_levels", 10)
    assert parse_retrain_name("pea") is None and parse_retrain_name("pea_sx") is None


def test_a_glob_over_sweep_jobs_groups_the_runs_by_design_mass(tmp_path, theta):
    sweep = tmp_path / "sweep"
    for variant in ("pea", "baseline"):
        for seed in (0, 1):
            make_run(sweep / f"mass_3_{variant}_s{seed}", variant, seed, 3.0, theta)
        make_run(sweep / f"mass_1_{variant}_s0", variant, 0, 1.0, theta)
    (sweep / "notes").mkdir()  # matched by the glob, but no run directory: left out
    (sweep / "multirun.yaml").write_text("")
    run_set = gather_run_set(sweep_cfg(tmp_path / "agg", f"run_set.dirs={sweep}/*", "retrain.design_mass=2.0"))
    assert [d.name for d in run_set.dirs] == ["mass_1_baseline_s0", "mass_1_pea_s0", "mass_3_baseline_s0",
                                              "mass_3_baseline_s1", "mass_3_pea_s0", "mass_3_pea_s1"]
    light, heavy = run_set.groups
    assert (light.design_mass, light.variants, light.seeds) == (1.0, ("pea", "baseline"), (0,))
    assert (heavy.design_mass, heavy.variants, heavy.seeds) == (3.0, ("pea", "baseline"), (0, 1))
    assert heavy.runs == {f"{v}_s{s}": sweep / f"mass_3_{v}_s{s}" / "retrain" / f"{v}_s{s}"
                          for v in ("pea", "baseline") for s in (0, 1)}
    assert list(heavy.runs) == ["pea_s0", "pea_s1", "baseline_s0", "baseline_s1"]
    # each group is measured as a run directory at its design mass: the velocity masses end there
    cfg = sweep_cfg(tmp_path / "agg", f"run_set.dirs={sweep}/*")
    assert list(evaluation_protocol(light.config(cfg), "velocity").masses) == [0.0, 1.0]
    assert list(evaluation_protocol(heavy.config(cfg), "velocity").masses) == [0.0, 3.0]
    assert cfg.retrain.design_mass == 3.0 and light.config(cfg).retrain.design_mass == 1.0
    # several design masses: one result directory each; the record names the group and the whole set
    assert run_set.eval_dir(light) == tmp_path / "agg" / "by_design_mass" / "mass_1" / "eval"
    record = run_set.record(heavy)
    assert record["design_mass"] == 3.0 and record["design_masses"] == [1.0, 3.0]
    assert [m["name"] for m in record["members"]] == ["pea_s0", "pea_s1", "baseline_s0", "baseline_s1"]
    assert all(m["provenance"]["commit"] == "c0ffee" for m in record["members"])
    assert record["provenance"]["unrecorded"] == [] and record["provenance"]["commit"] == "c0ffee"


def test_a_list_of_run_directories_holding_several_runs_each_is_one_set(tmp_path, theta):
    for seed in (0, 1):
        for variant in ("pea", "baseline", "baseline_levels"):
            make_run(tmp_path / f"seed{seed}", variant, seed, 3.0, theta)
    run_set = gather_run_set(sweep_cfg(tmp_path / "agg", f"run_set.dirs=[{tmp_path}/seed1,{tmp_path}/seed0]"))
    (group,) = run_set.groups
    assert group.variants == ("pea", "baseline", "baseline_levels") and group.seeds == (0, 1)
    assert [d.name for d in run_set.dirs] == ["seed1", "seed0"]  # in the order given
    assert run_set.eval_dir(group) == tmp_path / "agg" / "eval"  # one design mass: the run's own eval/


def test_without_run_set_dirs_the_set_is_the_run_directory_as_configured(tmp_path, theta, capsys):
    root = tmp_path / "run"
    make_run(root, "pea", 0, 3.0, theta, record=False)
    make_run(root, "baseline", 0, 3.0, theta, record=False)
    make_run(root, "pea", 4, 3.0, theta)  # not among retrain.seeds: not gathered
    cfg = sweep_cfg(root, "retrain.seeds=[0]", "retrain.design_mass=2.5")
    run_set = gather_run_set(cfg)
    (group,) = run_set.groups
    assert not run_set.configured and run_set.dirs == (root,)
    assert group.design_mass == 2.5 and group.variants == ("pea", "baseline") and group.seeds == (0,)
    assert group.runs == {"pea_s0": root / "retrain" / "pea_s0", "baseline_s0": root / "retrain" / "baseline_s0"}
    # one run directory: runs without a record are gathered, and named
    line = next(ln for ln in capsys.readouterr().out.splitlines() if "without provenance" in ln)
    assert "retrain/pea_s0" in line and "retrain/baseline_s0" in line
    assert run_set.check["unrecorded"] == [str(root / "retrain" / "pea_s0"), str(root / "retrain" / "baseline_s0")]


@pytest.mark.parametrize(("dirs", "named"), [
    ("{tmp}/nothing/*", "run_set.dirs pattern '{tmp}/nothing/*' matches no run directory"),
    ("[{tmp}/absent]", "run_set.dirs entry '{tmp}/absent' is not a directory"),
])
def test_a_glob_matching_nothing_or_a_missing_directory_is_refused_at_composition(tmp_path, dirs, named):
    (tmp_path / "nothing" / "eval").mkdir(parents=True)  # a match that is no run directory does not count
    with pytest.raises(ConfigError) as err:
        sweep_cfg(tmp_path / "agg", f"run_set.dirs={dirs.format(tmp=tmp_path)}")
    assert str(err.value).startswith(named.format(tmp=tmp_path)) and "\n" not in str(err.value)


def test_a_stage_refuses_a_glob_matching_nothing_in_one_line(tmp_path, monkeypatch, capsys):
    from legged_design.stages.payload import main

    line = stage_error_line(main, monkeypatch, capsys, "preset=tiny", f"run_dir={tmp_path / 'agg'}",
                            f"run_set.dirs={tmp_path}/sweep/*")
    assert f"'{tmp_path}/sweep/*' matches no run directory" in line


@pytest.mark.parametrize(("override", "named"), [
    ("run_set.dirs=3", "run_set.dirs = 3 must be a run directory, a glob or a list of them"),
    ("run_set.allow_differences=[comit]", "run_set.allow_differences entry 'comit' is neither"),
    ("run_set.allow_differences=[train.algoritm]", "entry 'train.algoritm' is neither"),
])
def test_run_set_values_of_the_wrong_kind_are_refused_naming_the_key(tmp_path, override, named):
    with pytest.raises(ConfigError, match=named):
        sweep_cfg(tmp_path, override)
    sweep_cfg(tmp_path, "run_set.allow_differences=[commit,worktree,design,provenance,train.algorithm,velocity]")


def test_expand_run_dirs_keeps_order_and_drops_duplicates(tmp_path):
    for name in ("b", "a"):
        (tmp_path / name / "retrain").mkdir(parents=True)
    found = expand_run_dirs([str(tmp_path / "b"), str(tmp_path / "*"), str(tmp_path / "a")])
    assert found == [tmp_path / "b", tmp_path / "a"]


def test_the_shared_configuration_leaves_out_exactly_the_swept_keys(tmp_path, theta):
    base = shared_config(job_cfg(tmp_path / "a", 3.0, theta))
    swept = shared_config(job_cfg(tmp_path / "b", 1.0, tmp_path / "other.json", "retrain.seeds=[7]",
                                  "retrain.variants=[baseline]", "name=job7", "seed=7",
                                  f"run_set.dirs={tmp_path}"))
    assert swept == base
    assert "run_dir" not in base and "seeds" not in base["retrain"] and "design_mass" not in base["retrain"]
    other = shared_config(job_cfg(tmp_path / "a", 3.0, theta, "retrain.max_iterations=7"))
    assert provenance_differences({"config": base}, {"config": other}) == [("retrain.max_iterations", 1, 7)]


def _two_jobs(tmp_path: Path, theta: Path, *extra_b: str, source_b: dict[str, Any] | None = None) -> DictConfig:
    """A sweep of two jobs (seeds 0 and 1, both variants); job b made with ``extra_b`` from ``source_b``."""
    for variant in ("pea", "baseline"):
        make_run(tmp_path / "sweep" / "a", variant, 0, 3.0, theta)
        make_run(tmp_path / "sweep" / "b", variant, 1, 3.0, theta, *extra_b, source=source_b)
    return sweep_cfg(tmp_path / "agg", f"run_set.dirs={tmp_path}/sweep/*")


def test_members_retrained_with_another_configuration_are_refused_naming_the_runs_and_the_key(tmp_path, theta):
    cfg = _two_jobs(tmp_path, theta, "train.algorithm.learning_rate=0.1", "retrain.max_iterations=9")
    with pytest.raises(RunSetError) as err:
        gather_run_set(cfg)
    message = str(err.value)
    assert "\n" not in message
    assert f"{tmp_path}/sweep/a/retrain/baseline_s0 and {tmp_path}/sweep/b/retrain/baseline_s1" in message
    assert "differ in retrain.max_iterations (1 vs 9) and 1 more key(s)" in message
    assert "run_set.allow_differences" in message
    # allowed, key by key or by section
    allowed = gather_run_set(sweep_cfg(tmp_path / "agg", f"run_set.dirs={tmp_path}/sweep/*",
                                       "run_set.allow_differences=[retrain.max_iterations,train]"))
    assert allowed.groups[0].seeds == (0, 1)
    assert allowed.check["allowed_differences"] == ["retrain.max_iterations", "train"]
    with pytest.raises(RunSetError, match="differ in train.algorithm.learning_rate"):
        gather_run_set(sweep_cfg(tmp_path / "agg", f"run_set.dirs={tmp_path}/sweep/*",
                                 "run_set.allow_differences=[retrain.max_iterations]"))


@pytest.mark.parametrize("key", ["commit", "worktree"])
def test_members_made_by_other_code_are_refused_unless_allowed(tmp_path, theta, key):
    cfg = _two_jobs(tmp_path, theta, source_b={**SOURCE, key: "other"})
    with pytest.raises(RunSetError, match=rf"differ in {key} \((c0ffee|clean) vs other\)"):
        gather_run_set(cfg)
    gather_run_set(sweep_cfg(tmp_path / "agg", f"run_set.dirs={tmp_path}/sweep/*",
                             f"run_set.allow_differences=[{key}]"))


def test_pea_members_at_one_design_mass_must_share_their_design_file(tmp_path, theta):
    other = design_file(tmp_path / "design2" / "theta.json", stiffness=0.9)
    make_run(tmp_path / "sweep" / "a", "pea", 0, 3.0, theta)
    make_run(tmp_path / "sweep" / "b", "pea", 1, 3.0, other)
    make_run(tmp_path / "sweep" / "c", "pea", 0, 1.0, other)  # another design mass, another design: fine
    with pytest.raises(RunSetError, match=r"a/retrain/pea_s0 and .*b/retrain/pea_s1 differ in design"):
        gather_run_set(sweep_cfg(tmp_path / "agg", f"run_set.dirs={tmp_path}/sweep/*"))
    run_set = gather_run_set(sweep_cfg(tmp_path / "agg", f"run_set.dirs=[{tmp_path}/sweep/a,{tmp_path}/sweep/c]"))
    assert [g.design_mass for g in run_set.groups] == [1.0, 3.0]


def test_a_member_without_provenance_is_refused_in_a_set_of_several_directories(tmp_path, theta):
    make_run(tmp_path / "sweep" / "a", "pea", 0, 3.0, theta)
    make_run(tmp_path / "sweep" / "b", "pea", 1, 3.0, theta, record=False)
    with pytest.raises(RunSetError) as err:
        gather_run_set(sweep_cfg(tmp_path / "agg", f"run_set.dirs={tmp_path}/sweep/*"))
    assert str(err.value).startswith(f"run set: {tmp_path}/sweep/b/retrain/pea_s1 has no provenance "
                                     "(no provenance.json)")
    assert "run_set.allow_differences=[provenance]" in str(err.value)
    run_set = gather_run_set(sweep_cfg(tmp_path / "agg", f"run_set.dirs={tmp_path}/sweep/*",
                                       "run_set.allow_differences=[provenance]"))
    assert run_set.check["unrecorded"] == [str(tmp_path / "sweep" / "b" / "retrain" / "pea_s1")]
    assert run_set.record(run_set.groups[0])["members"][1]["provenance"] is None


def test_a_record_made_for_another_checkpoint_counts_as_none(tmp_path, theta):
    d = make_run(tmp_path / "run", "pea", 0, 3.0, theta)
    assert read_provenance(d)[0]["commit"] == "c0ffee"
    (d / "model_2.pt").write_bytes(b"trained on")  # trained further outside the retrain stage
    record, why = read_provenance(d)
    assert record is None and why == "provenance.json was recorded for another checkpoint than model_2.pt"


def test_a_rerun_with_nothing_to_train_keeps_the_record_and_a_new_checkpoint_replaces_it(tmp_path, theta):
    d = make_run(tmp_path / "run", "pea", 0, 3.0, theta)
    cfg = job_cfg(tmp_path / "run", 3.0, theta)
    record_provenance(cfg, "pea", 0, d, {"commit": "later", "worktree": "clean"})
    assert json.loads((d / "provenance.json").read_text())["commit"] == "c0ffee"
    (d / "model_2.pt").write_bytes(b"trained on")
    record_provenance(cfg, "pea", 0, d, {"commit": "later", "worktree": "clean"})
    saved = json.loads((d / "provenance.json").read_text())
    assert saved["commit"] == "later" and saved["checkpoint"] == "model_2.pt"
    assert saved["swept"] == {"variant": "pea", "seed": 0, "design_mass": 3.0, "run_dir": str(tmp_path / "run"),
                              "name": "default"}
    assert saved["design_file"] == str(theta.resolve())


@pytest.mark.parametrize(("problem", "named"), [
    ("duplicate", "are both pea seed 0 at design mass 3 kg; leave one of their run directories out"),
    ("incomplete", "run set at design mass 3 kg lacks baseline_s1 (pea: seeds [0, 1]; baseline: seeds [0])"),
    ("unfinished", "retrain/baseline_s1 has no summary.json (unfinished or failed)"),
    ("empty", "holds no retraining run"),
])
def test_a_set_that_cannot_be_tabulated_is_refused_naming_the_runs(tmp_path, theta, problem, named):
    sweep = tmp_path / "sweep"
    make_run(sweep / "a", "pea", 0, 3.0, theta)
    make_run(sweep / "a", "baseline", 0, 3.0, theta)
    make_run(sweep / "b", "pea", 1, 3.0, theta)
    if problem == "duplicate":
        make_run(sweep / "c", "pea", 0, 3.0, theta)
    elif problem == "unfinished":
        make_run(sweep / "b", "baseline", 1, 3.0, theta, finished=False)
    elif problem == "empty":
        (sweep / "d" / "retrain" / "notes").mkdir(parents=True)
    if problem != "incomplete" and problem != "unfinished":
        make_run(sweep / "b", "baseline", 1, 3.0, theta)
    with pytest.raises(RunSetError) as err:
        gather_run_set(sweep_cfg(tmp_path / "agg", f"run_set.dirs={sweep}/*"))
    assert named in str(err.value) and "\n" not in str(err.value)


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(root), "-c", "user.name=t", "-c", "user.email=t@t", *args],
                          capture_output=True, text=True, check=True).stdout.strip()


def test_source_state_names_the_commit_and_the_uncommitted_changes(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q")
    (repo / "f.py").write_text("a = 1\n")
    _git(repo, "add", "f.py")
    _git(repo, "commit", "-q", "-m", "one")
    head = _git(repo, "rev-parse", "HEAD")
    assert source_state(repo) == {"commit": head, "worktree": "clean"}
    (repo / "f.py").write_text("a = 2\n")
    first = source_state(repo)["worktree"]
    (repo / "f.py").write_text("a = 3\n")
    second = source_state(repo)["worktree"]
    assert first.startswith("modified:") and second.startswith("modified:") and first != second
    # a package inside another checkout (an installed copy in a virtual environment there), or outside any
    (repo / "site-packages").mkdir()
    (tmp_path / "plain").mkdir()
    assert source_state(repo / "site-packages") == source_state(tmp_path / "plain") == {"commit": None,
                                                                                       "worktree": None}


# -------------------------------------------------------------------------------- stages over a run set
def _fake_payload(capacity: float, commands: list[str]) -> dict[str, Any]:
    def command() -> dict[str, Any]:
        return {"curve": [{"added_mass": 0.0, "fall_rate": 0.0, "passes": True}], "capacity_kg": capacity,
                "capacity_falls_only_kg": capacity, "fall_rate_at_0kg": 0.0}

    return {"commands": {c: command() for c in commands}, "capacity_kg": capacity,
            "capacity_falls_only_kg": capacity}


def test_the_payload_stage_writes_one_table_per_design_mass_and_the_report_shows_each(tmp_path, theta, monkeypatch):
    import legged_design.stages.payload as stage
    from legged_design.stages.report import build_report

    sweep = tmp_path / "sweep"
    capacity = {}  # a distinct capacity per run, to follow each into its table
    for mass, seeds in ((1.0, (0,)), (3.0, (0, 1))):
        for variant in ("pea", "baseline"):
            for seed in seeds:
                d = make_run(sweep / f"m{mass:g}_{variant}_s{seed}", variant, seed, mass, theta)
                capacity[d] = 0.25 * seed + (0.5 if variant == "pea" else 0.0) + mass
    cfg = sweep_cfg(tmp_path / "agg", f"run_set.dirs={sweep}/*", "name=agg")
    commands = list(cfg.payload.commands)
    monkeypatch.setattr(stage, "policy_payload", lambda d, pc, threads: _fake_payload(capacity[d], commands))
    result = stage.evaluate_payload(cfg)
    assert set(result) == {"by_design_mass"} and set(result["by_design_mass"]) == {"1.0", "3.0"}
    agg = RunPaths(tmp_path / "agg")
    for mass, tag, pea, baseline in ((1.0, "mass_1", [1.5], [1.0]), (3.0, "mass_3", [3.5, 3.75], [3.0, 3.25])):
        saved = json.loads((agg.design_mass_group(mass).eval / "payload.json").read_text())
        assert saved == json.loads(json.dumps(result["by_design_mass"][str(mass)]))
        assert saved["design_mass"] == mass and set(saved["runs"]) == {f"{v}_s{s}" for v in ("pea", "baseline")
                                                                       for s in range(len(pea))}
        assert saved["variants"]["pea"]["capacity_kg"]["per_seed"] == pea
        assert saved["variants"]["baseline"]["capacity_kg"]["per_seed"] == baseline
        assert saved["pea_minus_baseline_kg"]["pairs"] == len(pea)
        assert saved["run_set"]["design_mass"] == mass and len(saved["run_set"]["members"]) == 2 * len(pea)
        assert Path(saved["figure"]) == tmp_path / "agg" / "by_design_mass" / tag / "eval" / "payload.png"
    assert not (agg.eval / "payload.json").exists()
    index = json.loads(agg.run_set_index.read_text())
    assert [(g["design_mass"], g["eval_dir"]) for g in index["groups"]] == [
        (1.0, "by_design_mass/mass_1/eval"), (3.0, "by_design_mass/mass_3/eval")]

    report = (build_report(cfg).parent / "report.md").read_text()
    assert report.count("## Run set at design mass") == 2 and report.count("## 4b. Payload") == 2
    assert "Not run yet: payload capacity" not in report  # it is there, per design mass
    assert "Not run yet: velocity protocol" in report  # not run for this set
    assert "6 retraining runs gathered from 6 run directories" in report
    assert "Design mass 1 kg" in report and "Design mass 3 kg" in report
    assert (tmp_path / "agg" / "report" / "figures" / "by_design_mass_mass_3_eval_payload.png").is_file()


def test_one_run_directory_grown_by_later_code_is_gathered_with_its_commits_reported(tmp_path, theta, capsys):
    # a pipeline's runs, then more seeds by a later commit and a headline's evaluation overrides: one set
    run = tmp_path / "run"
    for variant in ("pea", "baseline"):
        make_run(run, variant, 0, 3.0, theta)
        make_run(run, variant, 1, 3.0, theta, "velocity.num_envs=50", "payload.num_envs=50",
                 source={"commit": "beef", "worktree": "clean"})
    cfg = compose_config([f"run_dir={run}", "retrain.seeds=[0,1]", f"retrain.theta_file={theta}"])
    run_set = gather_run_set(cfg)
    assert run_set.check["commits"] == ["beef", "c0ffee"]
    assert "retrained by 2 commits (beef, c0ffee)" in capsys.readouterr().out
    # what shapes the policies must still agree in one directory
    make_run(run, "pea", 1, 3.0, theta, "train.algorithm.learning_rate=0.1", weights=b"other")
    with pytest.raises(RunSetError, match="differ in train.algorithm.learning_rate"):
        gather_run_set(cfg)


def test_the_evaluation_protocols_and_thread_counts_are_no_part_of_the_shared_configuration(tmp_path, theta):
    base = shared_config(job_cfg(tmp_path / "a", 3.0, theta))
    assert set(base) <= {"robot", "sim", "env", "control", "rewards", "train", "selection", "task", "retrain"}
    other = shared_config(job_cfg(tmp_path / "a", 3.0, theta, "velocity.num_envs=7", "train.torch_threads=3",
                                  "env.num_threads=1", "payload.max_mass=1.0"))
    assert other == base


def test_the_reference_policy_is_the_one_every_member_fine_tuned_from(tmp_path, theta):
    run = tmp_path / "run"
    start = tmp_path / "base" / "train" / "model_9.pt"
    start.parent.mkdir(parents=True)
    start.write_bytes(b"w")
    dirs = [make_run(run, v, 0, 3.0, theta) for v in ("pea", "baseline")]
    cfg = compose_config([f"run_dir={run}", "retrain.seeds=[0]", f"retrain.theta_file={theta}"])
    assert gather_run_set(cfg).groups[0].base_policy_dir() is None  # trained from scratch: no reference
    for d in dirs:
        (d / "config.yaml").write_text(f"retrain:\n  design_mass: 3.0\ntrain:\n  init_checkpoint: {start}\n")
    assert gather_run_set(cfg).groups[0].base_policy_dir() == start.parent
    (dirs[1] / "config.yaml").write_text("retrain:\n  design_mass: 3.0\ntrain:\n  init_checkpoint: /elsewhere.pt\n")
    assert gather_run_set(cfg).groups[0].base_policy_dir() is None  # two starting policies: none is the reference
