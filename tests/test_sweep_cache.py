"""The one cache of policy measurements: reused only for the same checkpoint bytes and the same protocol."""

from __future__ import annotations

import json

from omegaconf import OmegaConf

from legged_design.analysis.sweep_cache import cached_sweep


class Counter:
    """A measurement that returns how often it was called."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self) -> dict[str, int]:
        self.calls += 1
        return {"measured": self.calls}


def test_the_same_checkpoint_bytes_and_protocol_reuse_the_result(tmp_path):
    ckpt = tmp_path / "model_4.pt"
    ckpt.write_bytes(b"weights A")
    measure = Counter()
    assert cached_sweep(tmp_path, ckpt, {"num_envs": 2, "masses": [0.0, 1.0]}, "s.json", measure) == {"measured": 1}
    # the same protocol as an OmegaConf node, a tuple for the list: the same plain data
    again = cached_sweep(tmp_path, ckpt, OmegaConf.create({"num_envs": 2, "masses": [0.0, 1.0]}), "s.json", measure)
    assert again == {"measured": 1} and measure.calls == 1
    assert cached_sweep(tmp_path, ckpt, {"num_envs": 2, "masses": (0.0, 1.0)}, "s.json", measure) == {"measured": 1}
    assert measure.calls == 1


def test_a_checkpoint_rewritten_under_the_same_name_is_measured_again(tmp_path):
    ckpt = tmp_path / "model_4.pt"
    ckpt.write_bytes(b"weights A")
    measure = Counter()
    cached_sweep(tmp_path, ckpt, {"num_envs": 2}, "s.json", measure)
    ckpt.write_bytes(b"weights B")  # retrained: same file name, other bytes
    assert cached_sweep(tmp_path, ckpt, {"num_envs": 2}, "s.json", measure) == {"measured": 2}
    assert cached_sweep(tmp_path, ckpt, {"num_envs": 2}, "s.json", measure) == {"measured": 2}
    assert measure.calls == 2


def test_another_protocol_is_measured_again(tmp_path):
    ckpt = tmp_path / "model_4.pt"
    ckpt.write_bytes(b"weights A")
    measure = Counter()
    cached_sweep(tmp_path, ckpt, {"num_envs": 2, "v_max": 0.4}, "s.json", measure)
    assert cached_sweep(tmp_path, ckpt, {"num_envs": 2, "v_max": 0.6}, "s.json", measure) == {"measured": 2}
    assert cached_sweep(tmp_path, ckpt, {"num_envs": 3, "v_max": 0.6}, "s.json", measure) == {"measured": 3}
    # the key is kept with the result: the file says what it was measured for
    saved = json.loads((tmp_path / "s.json").read_text())
    assert saved["key"]["protocol"] == {"num_envs": 3, "v_max": 0.6} and saved["result"] == {"measured": 3}


def test_a_corrupt_or_foreign_cache_file_is_measured_again_and_replaced(tmp_path):
    ckpt = tmp_path / "model_4.pt"
    ckpt.write_bytes(b"weights A")
    measure = Counter()
    cache = tmp_path / "s.json"
    cache.write_text('{"key": {"checkpoint_sha2')  # a half-written file
    assert cached_sweep(tmp_path, ckpt, {"num_envs": 2}, "s.json", measure) == {"measured": 1}
    cache.write_bytes(b"\xff\xfe not text")
    assert cached_sweep(tmp_path, ckpt, {"num_envs": 2}, "s.json", measure) == {"measured": 2}
    cache.write_text(json.dumps([1, 2, 3]))  # valid JSON, not a kept result
    assert cached_sweep(tmp_path, ckpt, {"num_envs": 2}, "s.json", measure) == {"measured": 3}
    # replaced by a good one: reused from now on
    assert cached_sweep(tmp_path, ckpt, {"num_envs": 2}, "s.json", measure) == {"measured": 3}
    assert measure.calls == 3
