"""The walking-policy regression check's comparison, on hand-built judgements."""

from __future__ import annotations

import pytest

from legged_design.analysis.regression import EXACT, TOLERANCE, chosen_judgement, judgement_differences


def _cell(fall: float | None = 0.0, vx: float | None = 0.3, passes: bool = True, why: str | None = None) -> dict:
    return {"fall_rate": fall, "vx_mean": vx, "vy_mean": 0.0, "vy_abs_mean": 0.02, "yaw_mean": 0.0,
            "yaw_abs_mean": 0.05, "speed_abs_mean": vx, "passes": passes, "why_fails": why}


def test_equal_judgements_and_moves_within_tolerance_give_no_line():
    archived = {"0.0": {"walk_0.3": _cell(), "stand": _cell(vx=0.0)}}
    assert judgement_differences(archived, archived) == []
    nudged = {"0.0": {"walk_0.3": _cell(fall=0.04, vx=0.32), "stand": _cell(vx=0.01)}}
    assert judgement_differences(archived, nudged) == []
    assert len(judgement_differences(archived, nudged, EXACT)) == 5  # walk: fall, vx, speed; stand: vx, speed


def test_a_moved_figure_a_changed_verdict_and_a_lost_cell_are_named():
    archived = {"0.0": {"walk_0.3": _cell(), "stand": _cell(vx=0.0)}, "3.0": {"walk_0.3": _cell()}}
    measured = {"0.0": {"walk_0.3": _cell(fall=0.4, passes=False, why="falls 40 % > 5 %"),
                        "stand": _cell(vx=0.0)}}
    lines = judgement_differences(archived, measured)
    assert "+0 kg walk_0.3: passed in the archive, now fails: falls 40 % > 5 %" in lines
    assert "+0 kg walk_0.3: fall_rate 0.0000 -> 0.4000 (tolerance 0.06)" in lines
    assert "+3 kg walk_0.3: only in the archive" in lines
    assert len(lines) == 3


def test_a_figure_measured_on_one_side_only_counts_as_moved():
    lines = judgement_differences({"0.0": {"walk_0.3": _cell()}}, {"0.0": {"walk_0.3": _cell(vx=None)}})
    assert "+0 kg walk_0.3: vx_mean 0.3000 -> none (tolerance 0.03)" in lines


def test_the_chosen_judgement_is_the_selected_candidates():
    record = {"checkpoint": "model_400.pt", "candidates": [
        {"checkpoint": "model_450.pt", "judged": {"0.0": {"stand": _cell(passes=False)}}},
        {"checkpoint": "model_400.pt", "judged": {"0.0": {"stand": _cell()}}}]}
    assert chosen_judgement(record)["0.0"]["stand"]["passes"] is True
    with pytest.raises(ValueError, match="model_300.pt"):
        chosen_judgement({**record, "checkpoint": "model_300.pt"})
    assert set(TOLERANCE) == set(EXACT)
