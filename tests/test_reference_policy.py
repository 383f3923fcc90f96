"""The reference base policy still walks on today's code: the walking-policy regression test.

``reference/bolt_quick/`` is the archive of a quick Bolt pipeline (``make archive``). Its base policy was chosen by
the checkpoint selection on held-out episodes: 50 robots per command (walk 0.3 m/s, stand, turn 0.5 rad/s) and
judged mass, 10 s measured after 1 s of settling, each cell judged by the task definition (at most 5 % falls and
the command done). The test restores the archive as a new user would, runs the same protocol again on today's
environment, control law and physics, and asks that

- at 0 kg, the policy still walks at 0.3 m/s, stands and turns by the task definition (at the design mass, +3 kg,
  which its curriculum never reached, it falls, as archived), and
- every cell figure (fall rate, forward, lateral and yaw speeds) reproduces the archived one: to rounding on the CPU
  type the archive was made on, within :data:`~legged_design.analysis.regression.TOLERANCE` on another one.

The second test changes what the policy walks on (the observation layout, the control law's gains) and shows that
the same comparison then reports differences: the check can fail.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from omegaconf import OmegaConf, open_dict

from legged_design.analysis.regression import EXACT, TOLERANCE, chosen_judgement, judgement_differences
from legged_design.analysis.selection import HeldOutEpisodes
from legged_design.config.env import ObsTermConfig
from legged_design.config.saved import load_saved_config
from legged_design.rl import SELECTION_FILE
from legged_design.run_archive import machine, read_manifest, restore_archive

REFERENCE = Path(__file__).resolve().parents[1] / "reference" / "bolt_quick"


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory) -> Path:
    """The reference archive restored into a fresh run directory (every file checked against its manifest)."""
    assert (REFERENCE / "MANIFEST.json").is_file(), f"{REFERENCE}: no reference archive (make archive)"
    run = tmp_path_factory.mktemp("reference") / "bolt_quick"
    restore_archive(REFERENCE, run)
    return run


def _judge(run: Path, change=None) -> tuple[dict, dict, dict]:
    """(archived judgement, measured judgement, the protocol) of the run's selected base policy; ``change`` edits
    the training configuration the policy is run with before the episodes are built."""
    train = run / "train"
    record = json.loads((train / SELECTION_FILE).read_text())
    cfg = load_saved_config(train / "config.yaml", quiet=True)
    proto = record["protocol"]  # the archived episodes: robots, commands, masses, seconds, seed, task definition
    if change is not None:
        with open_dict(cfg):
            change(cfg)
    measured = HeldOutEpisodes(cfg, proto)(train / record["checkpoint"])
    return chosen_judgement(record), measured["judged"], proto


def _tolerance() -> dict[str, float]:
    """Rounding on the archive's own kind of machine (CPU type, core count, so torch's thread count, and the torch
    and MuJoCo versions), else :data:`TOLERANCE`."""
    made_on, here = read_manifest(REFERENCE).get("machine") or {}, machine()

    def kind(m: dict) -> tuple:
        packages = m.get("packages") or {}
        return m.get("processor"), m.get("cpus"), packages.get("torch"), packages.get("mujoco")

    return EXACT if kind(made_on) == kind(here) else TOLERANCE


def test_the_reference_policy_walks_stands_and_turns_and_reproduces_its_archived_figures(reference_run):
    archived, measured, proto = _judge(reference_run)
    assert proto["num_envs"] >= 50 and proto["duration_s"] >= 10.0
    walked = {c for c, cell in archived["0.0"].items() if cell["passes"]}
    assert walked >= {"walk_0.3", "stand", "turn_0.5"}, "the archived base policy does not walk at 0 kg"
    now = measured["0.0"]
    failing = [f"{c}: {now[c]['why_fails']}" for c in sorted(walked) if not now[c]["passes"]]
    assert not failing, "the reference policy no longer does the task at 0 kg: " + "; ".join(failing)
    assert all(now[c]["fall_rate"] <= proto["max_fall_rate"] for c in walked)
    lines = judgement_differences(archived, measured, _tolerance())  # every judged mass, the falls at +3 kg too
    assert not lines, f"{len(lines)} figures differ from the archive:\n" + "\n".join(lines)


def _reversed_observations(cfg) -> None:
    terms = OmegaConf.to_container(cfg.env.observations.policy)
    cfg.env.observations.policy = {k: ObsTermConfig(**v) for k, v in reversed(list(terms.items()))}


def _halved_gains(cfg) -> None:
    cfg.control.kp = {"HAA": 2.0, "HFE": 2.0, "KFE": 2.0}  # half of robot.yaml's P gains


@pytest.mark.parametrize("change", [_reversed_observations, pytest.param(_halved_gains, marks=pytest.mark.slow)],
                         ids=["observation-layout", "control-gains"])
def test_the_check_fails_when_what_the_policy_walks_on_changes(reference_run, change):
    archived, measured, _ = _judge(reference_run, change)
    lines = judgement_differences(archived, measured, TOLERANCE)
    print(f"{change.__name__}: {len(lines)} differences, e.g. " + "; ".join(lines[:4]))
    assert lines, f"{change.__name__} changed nothing the check sees"
