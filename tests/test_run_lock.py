"""One writer per stage of a run directory (``legged_design.run_lock``): a second process stops with one line
naming the holder, a crashed holder's lock is taken over (and that is said), the lock is re-entrant within one
process, and every stage takes it: its entry point, and the pipeline around each stage it runs in-process.

The last test is the case as a new user met it: two trainings of one run directory started seconds apart. Before
the lock, both ran to exit 0 and ``progress.jsonl`` held 78 lines for 40 iterations."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from legged_design.run_lock import RunLockError, hold, hold_existing, holder, lock_path

ROOT = Path(__file__).resolve().parents[1]

HOLDER = textwrap.dedent("""
    import os, signal, sys, time
    from legged_design.run_lock import hold
    with hold(sys.argv[1], sys.argv[2]):
        print("held", flush=True)
        if sys.argv[3] == "crash":
            os.kill(os.getpid(), signal.SIGKILL)
        time.sleep(float(sys.argv[3]))
""")


def _holding_process(run_dir: Path, stage: str, then: str) -> subprocess.Popen:
    """A process that holds ``stage`` of ``run_dir`` and then sleeps ``then`` seconds or (``crash``) kills itself;
    returned once it holds the lock."""
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(run_dir), stage, then], cwd=ROOT,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_process_is_refused_with_the_holder_and_the_fix(tmp_path):
    proc = _holding_process(tmp_path, "train", "60")
    try:
        record = holder(tmp_path, "train")
        assert record is not None and record["pid"] == proc.pid and record["stage"] == "train"
        with pytest.raises(RunLockError) as err:
            with hold(tmp_path, "train"):
                pytest.fail("the lock of a live holder was taken")
        message = str(err.value)
        assert f"pid {proc.pid}" in message and "stage train" in message and "run_dir=" in message
        assert "\n" not in message
        with hold(tmp_path, "rollout"):  # another stage of the same directory is free
            pass
    finally:
        proc.kill()
        proc.wait()
    with hold(tmp_path, "train"):  # the holder is gone: free again
        assert holder(tmp_path, "train")["pid"] == os.getpid()


def test_a_crashed_holder_is_taken_over_and_that_is_said(tmp_path, capsys):
    proc = _holding_process(tmp_path, "retrain", "crash")
    assert proc.wait() == -signal.SIGKILL
    assert holder(tmp_path, "retrain")["pid"] == proc.pid  # its record stayed behind
    with hold(tmp_path, "retrain"):
        out = capsys.readouterr().out
        lines = [line for line in out.splitlines() if "taking over" in line]
        assert len(lines) == 1 and f"pid {proc.pid}" in lines[0] and "gone" in lines[0]
        assert holder(tmp_path, "retrain")["pid"] == os.getpid()
    assert holder(tmp_path, "retrain") is None  # a clean release leaves no record to report
    with hold(tmp_path, "retrain"):
        assert "taking over" not in capsys.readouterr().out


def test_the_lock_is_reentrant_within_a_process_and_released_on_an_exception(tmp_path):
    with pytest.raises(ZeroDivisionError):
        with hold(tmp_path, "pipeline"), hold(tmp_path, "train"), hold(tmp_path, "train"):
            assert holder(tmp_path, "train")["pid"] == os.getpid()
            1 / 0  # noqa: B018 - a stage failing inside the lock
    assert holder(tmp_path, "train") is None and holder(tmp_path, "pipeline") is None
    proc = _holding_process(tmp_path, "train", "0")  # another process gets it at once
    proc.wait()


def test_holding_every_existing_lock_refuses_while_one_stage_is_written(tmp_path):
    with hold(tmp_path, "report"):
        pass
    proc = _holding_process(tmp_path, "velocity", "60")
    try:
        with pytest.raises(RunLockError, match=f"stage velocity is being written by pid {proc.pid}"):
            with hold_existing(tmp_path):
                pass
    finally:
        proc.kill()
        proc.wait()
    with hold_existing(tmp_path):
        assert {holder(tmp_path, s)["pid"] for s in ("report", "velocity")} == {os.getpid()}


def test_stage_names_follow_the_pipeline_and_every_pipeline_stage_holds_its_lock(tmp_path, monkeypatch):
    from legged_design.stages import pipeline
    from legged_design.stages.common import stage_name

    def headline(cfg):  # stands for a stage function
        return None

    headline.__module__ = "legged_design.stages.headline_table"
    assert stage_name(headline) == "headline-table"
    seen = {}

    def stage(name):
        def run(cfg):
            lock = pipeline.LOCKS.get(name, name)
            seen[name] = (holder(tmp_path, lock) or {}).get("pid")
        return run

    monkeypatch.setattr(pipeline, "STAGES", [(n, stage(n)) for n in ("train", "eval-walk", "report")])
    from omegaconf import OmegaConf

    pipeline.run_pipeline(OmegaConf.create({"run_dir": str(tmp_path), "preset": "tiny", "robot": {"name": "bolt"}}))
    assert seen == {"train": os.getpid(), "eval-walk": os.getpid(), "report": os.getpid()}
    assert lock_path(tmp_path, "play").is_file()  # eval-walk takes the play stage's lock


def test_two_trainings_of_one_run_directory_one_refused_and_40_progress_lines(tmp_path):
    run_dir = tmp_path / "R"
    command = [sys.executable, "-m", "legged_design.stages.train", "preset=tiny", f"run_dir={run_dir}",
               "train.max_iterations=40", "selection.enabled=false"]
    first = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while (holder(run_dir, "train") or {}).get("pid") != first.pid:  # started, and holding its lock
            assert first.poll() is None and time.time() < deadline, "the first training did not take its lock"
            time.sleep(0.5)
        time.sleep(3)
        second = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert first.poll() is None, "the first training ended before the second was refused"
    finally:
        first_err = first.communicate(timeout=600)[1]
    assert first.returncode == 0, first_err
    assert second.returncode == 2, second.stderr
    lines = [line for line in second.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and f"pid {first.pid}" in lines[0], second.stderr
    assert "run_dir=" in lines[0] and "Traceback" not in second.stderr
    progress = (run_dir / "train" / "progress.jsonl").read_text().splitlines()
    assert len(progress) == 40
    assert [json.loads(line)["iteration"] for line in progress] == list(range(40))
    assert holder(run_dir, "train") is None  # released at exit
