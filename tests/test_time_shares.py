"""The split of a profile into physics, network forward, backward and other (legged_design.sim.time_shares)."""

from __future__ import annotations

import pytest
import torch

from legged_design.sim.time_shares import PhaseProfiler, category_of, function_label, time_shares


def test_labels_fall_into_their_categories() -> None:
    assert category_of("<built-in method mujoco._batch.step>") == "physics"
    assert category_of("{method 'run_backward' of 'torch._C._EngineBase' objects}") == "backward"
    assert category_of("{built-in method torch._C._nn.linear}") == "network"
    assert category_of("{built-in method torch._C._nn.elu}") == "network"
    assert category_of("/v/site-packages/warp/context.py:1500(capture_launch)") == "physics"
    assert category_of("/x/legged_design/sim/warp_sim.py:90(step)") == "other"
    assert category_of("/x/legged_design/rewards/manager.py:61(compute)") == "other"
    assert function_label(("~", 0, "{built-in method torch.cat}")) == "{built-in method torch.cat}"
    assert function_label(("/a/b.py", 3, "f")) == "/a/b.py:3(f)"

def test_shares_sum_own_times_per_category_and_rank_the_top() -> None:
    entries = [("{built-in method mujoco._batch.step}", 3.0), ("{built-in method torch._C._nn.linear}", 1.0),
               ("{built-in method torch._C._nn.elu}", 0.5), ("/p/env.py:1(step)", 0.5)]
    out = time_shares(entries, top=2)
    assert out["total_s"] == pytest.approx(5.0)
    assert out["seconds"] == pytest.approx({"physics": 3.0, "backward": 0.0, "network": 1.5, "other": 0.5})
    assert out["shares"]["physics"] == pytest.approx(0.6)
    assert [e["function"] for e in out["top"]] == ["{built-in method mujoco._batch.step}",
                                                   "{built-in method torch._C._nn.linear}"]
    assert time_shares([])["shares"]["other"] == 0.0

def test_the_phase_profiler_puts_the_update_in_learning_and_the_rest_in_collection() -> None:
    net = torch.nn.Sequential(torch.nn.Linear(16, 64), torch.nn.ELU(), torch.nn.Linear(64, 1))
    x = torch.randn(512, 16)

    def update() -> None:
        net(x).square().mean().backward()

    profiler = PhaseProfiler()
    profiled_update = profiler.wrap(update)
    profiler.start()
    with torch.no_grad():
        for _ in range(20):
            net(x)  # inference: collection
    profiled_update()
    profiler.stop()
    shares = profiler.shares()
    assert shares["learning"]["seconds"]["backward"] > 0.0
    assert shares["collection"]["seconds"]["backward"] == 0.0
    assert shares["collection"]["seconds"]["network"] > 0.0
