"""The pipeline's estimate of its time left, from this machine's stage times (legged_design.stage_times)."""

from __future__ import annotations

from legged_design import stage_times


def test_the_estimate_sums_the_last_times_of_the_stages_left_and_names_the_unknown_ones(tmp_path):
    path = stage_times.history_path(tmp_path / "runs" / "default")
    assert path == tmp_path / "runs" / stage_times.HISTORY
    assert stage_times.load(path) == {}
    stage_times.record(path, "bolt/quick", "train", 700.0, "t0")
    stage_times.record(path, "bolt/quick", "rollout", 900.0, "t1")
    stage_times.record(path, "bolt/quick", "train", 760.0, "t2")  # the newest time wins
    stage_times.record(path, "go1/quick", "train", 1200.0, "t3")
    history = stage_times.load(path)
    assert stage_times.estimate_left(history, "bolt/quick", ["train", "rollout"]) == (1660.0, [])
    assert stage_times.estimate_left(history, "bolt/quick", ["rollout", "optimize"]) == (900.0, ["optimize"])
    assert stage_times.estimate_left(history, "bolt/tiny", ["train"]) == (0.0, ["train"])
    text = stage_times.describe(900.0, ["optimize"], "bolt/quick")
    assert text == ("about 15 min left by this machine's last bolt/quick stage times, not counting optimize "
                    "(no time yet)")
    assert stage_times.describe(0.0, ["train"], "bolt/tiny").startswith("no estimate yet")


def test_an_unreadable_history_gives_no_estimate_instead_of_an_error(tmp_path):
    path = tmp_path / stage_times.HISTORY
    path.write_text("{not json")
    assert stage_times.load(path) == {}
    stage_times.record(path, "bolt/quick", "train", 10.0, "t")
    assert stage_times.load(path)["bolt/quick"]["train"]["wall_time_s"] == 10.0
