"""Result files are replaced whole: the new content or the old, never a half-written or leftover temporary."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from legged_design.jsonio import write_json, write_text


def test_write_text_replaces_the_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "table.md"
    write_text(path, "| a |\n")
    write_text(path, "| b |\n")
    assert path.read_text() == "| b |\n"
    assert sorted(p.name for p in path.parent.iterdir()) == ["table.md"]


def test_write_json_that_cannot_serialise_keeps_the_old_file(tmp_path: Path) -> None:
    path = tmp_path / "result.json"
    write_json(path, {"capacity_kg": np.float32(2.5), "masses": np.arange(3)})
    before = path.read_text()
    assert json.loads(before) == {"capacity_kg": 2.5, "masses": [0, 1, 2]}
    with pytest.raises(TypeError, match="not JSON serialisable: object"):
        write_json(path, {"capacity_kg": object()})
    assert path.read_text() == before
