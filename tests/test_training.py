"""The training stage on a tiny configuration: real rsl_rl PPO, checkpoints, resume, evaluation, export."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from legged_design.errors import InputError
from legged_design.rl import CheckpointError, checkpoints
from legged_design.stages.play import evaluate_walking
from legged_design.training import check_resume_config, run_training


def _digests(directory: str | Path) -> dict[str, str]:
    """Name -> SHA-256 of every file in ``directory``."""
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in Path(directory).iterdir() if p.is_file()}


def test_two_iterations_write_a_checkpoint_and_resume(make_cfg):
    cfg = make_cfg("train.max_iterations=2")
    summary = run_training(cfg)
    train_dir = cfg.run_dir + "/train"
    assert [p.name for p in checkpoints(train_dir)] == ["model_0.pt", "model_1.pt"]
    assert summary["env_steps"] == 2 * 8 * 16
    progress = [json.loads(line) for line in open(f"{train_dir}/progress.jsonl")]
    assert [r["iteration"] for r in progress] == [0, 1]
    # re-running with a larger budget continues at iteration 2 instead of starting over
    cfg.train.max_iterations = 3
    run_training(cfg)
    assert [p.name for p in checkpoints(train_dir)][-1] == "model_2.pt"
    progress = [json.loads(line) for line in open(f"{train_dir}/progress.jsonl")]
    assert [r["iteration"] for r in progress] == [0, 1, 2]
    # and a finished run does nothing
    assert run_training(cfg)["iterations"] == 3


def test_a_finished_run_is_returned_without_building_an_environment(make_cfg, monkeypatch):
    import legged_design.training as training

    cfg = make_cfg("train.max_iterations=2")
    trained = run_training(cfg)

    def no_env(*args, **kwargs):
        raise AssertionError("an environment was built for a finished run")

    monkeypatch.setattr(training, "LeggedEnv", no_env)
    assert run_training(cfg) == trained
    cfg.train.max_iterations = 3  # something left to train: the environment is needed again
    with pytest.raises(AssertionError, match="environment was built"):
        run_training(cfg)


@pytest.mark.slow  # video and ONNX / TorchScript export
def test_play_evaluates_and_exports_matching_onnx(make_cfg):
    cfg = make_cfg("train.max_iterations=1", "play.video=true")
    run_training(cfg)
    result = evaluate_walking(cfg)
    assert {"vx_cmd", "vx_mean", "vx_abs_error", "fall_rate"} <= set(result["commands"][0])
    assert len(result["commands"]) == 3
    assert result["export"]["onnx_max_abs_diff"] < 1e-5
    assert result["export"]["torchscript_max_abs_diff"] < 1e-6
    assert (cfg.run_dir + "/train/play.mp4") == result["video"]
    with open(result["video"], "rb") as f:
        assert len(f.read()) > 1000


def test_play_without_checkpoint_names_the_fix(make_cfg):
    with pytest.raises(CheckpointError, match=r"no checkpoint .* run `make train`"):
        evaluate_walking(make_cfg())


def test_resume_skips_a_checkpoint_cut_short_by_a_kill(make_cfg):
    cfg = make_cfg("train.max_iterations=2")
    run_training(cfg)
    train_dir = cfg.run_dir + "/train"
    last = checkpoints(train_dir)[-1]
    last.write_bytes(last.read_bytes()[:100])  # what a kill in the middle of torch.save leaves
    cfg.train.max_iterations = 3
    run_training(cfg)
    assert [p.name for p in checkpoints(train_dir)] == ["model_0.pt", "model_1.pt", "model_2.pt"]
    assert (Path(train_dir) / "model_1.pt.corrupt").stat().st_size == 100
    progress = [json.loads(line)["iteration"] for line in open(f"{train_dir}/progress.jsonl")]
    assert progress == [0, 1, 2]


def test_resume_with_another_network_is_refused_and_changes_nothing(make_cfg):
    run_training(make_cfg("train.max_iterations=2"))
    train_dir = Path(make_cfg().run_dir) / "train"
    before = _digests(train_dir)
    assert {"model_0.pt", "model_1.pt", "config.yaml"} <= set(before)
    cfg = make_cfg("train.max_iterations=3", "train.actor.hidden_dims=[32,32]")
    with pytest.raises(InputError) as caught:
        run_training(cfg)
    message = str(caught.value)
    assert "\n" not in message
    assert str(train_dir) in message
    assert "train.actor.hidden_dims: [128, 128] -> [32, 32]" in message
    assert "max_iterations" not in message  # a larger budget is how a run continues, not a difference
    assert "name=" in message
    assert _digests(train_dir) == before  # nothing renamed, rewritten or added
    assert not list(train_dir.glob("*.corrupt"))


def test_resume_ignores_the_budget_and_the_settings_of_later_stages(make_cfg):
    run_training(make_cfg("train.max_iterations=1"))
    train_dir = Path(make_cfg().run_dir) / "train"
    saved = (train_dir / "config.yaml").read_bytes()
    assert OmegaConf.load(train_dir / "config.yaml").velocity.num_envs != 3
    run_training(make_cfg("train.max_iterations=2", "velocity.num_envs=3", "cot.num_envs=3", "train.torch_threads=1",
                          "env.num_threads=1", "train.save_interval=2"))
    progress = [json.loads(line)["iteration"] for line in open(train_dir / "progress.jsonl")]
    assert progress == [0, 1]  # continued at iteration 1, not started over
    assert (train_dir / "config.yaml").read_bytes() == saved  # still the record of how the run was made


def test_resume_refusal_lists_three_differences_then_counts_the_rest(make_cfg, tmp_path):
    OmegaConf.save(make_cfg(), tmp_path / "config.yaml", resolve=True)
    check_resume_config(make_cfg("play.num_envs=7", "design.bo.budget=9", "retrain.max_iterations=5",
                                 "rollout.num_envs=3", "train.max_iterations=50"), tmp_path)
    changed = make_cfg("seed=3", "control.torque_limit=2.0", "env.num_envs=4", "train.algorithm.gamma=0.9",
                       "train.critic.hidden_dims=[8]")
    with pytest.raises(InputError) as caught:
        check_resume_config(changed, tmp_path)
    message = str(caught.value)
    assert "\n" not in message
    limit = json.dumps(make_cfg().control.torque_limit)  # the configured motor limit, as config.yaml stores it
    assert (f"(env.num_envs: 16 -> 4; control.torque_limit: {limit} -> 2.0; train.algorithm.gamma: 0.99 -> 0.9 and "
            "2 more)") in message


def test_a_readable_checkpoint_that_does_not_fit_is_an_error_not_corruption(make_cfg):
    run_training(make_cfg("train.max_iterations=2"))
    train_dir = Path(make_cfg().run_dir) / "train"
    (train_dir / "config.yaml").unlink()  # a run from before config.yaml was kept: no settings check
    before = {k: v for k, v in _digests(train_dir).items() if k.endswith(".pt")}
    with pytest.raises(InputError, match=r"model_1\.pt does not fit .*size mismatch"):
        run_training(make_cfg("train.max_iterations=3", "train.actor.hidden_dims=[32,32]"))
    assert {k: v for k, v in _digests(train_dir).items() if k.endswith(".pt")} == before
    assert not list(train_dir.glob("*.corrupt"))
    # with its own settings the old run resumes unchecked and gets its config.yaml back
    run_training(make_cfg("train.max_iterations=3"))
    progress = [json.loads(line)["iteration"] for line in open(train_dir / "progress.jsonl")]
    assert progress == [0, 1, 2]
    assert OmegaConf.load(train_dir / "config.yaml").train.actor.hidden_dims == [128, 128]


def test_play_uses_the_control_type_the_policy_was_trained_with(make_cfg):
    run_training(make_cfg("train.max_iterations=1", "control=T"))
    result = evaluate_walking(make_cfg("play.video=false", "play.export=false"))  # the command line says P
    assert result["control_type"] == "T"


def test_a_design_conditioned_fine_tune_starts_as_the_trained_policy_with_its_input_widened(make_cfg):
    """The conditioned policy's actor gets the spring design as 12 more inputs, at zero weight: from the trained
    policy's checkpoint it computes the same actions and values as that policy, whatever the design."""
    import torch
    from rsl_rl.runners import OnPolicyRunner
    from tensordict import TensorDict

    from legged_design.envs.legged_env import LeggedEnv
    from legged_design.rl import load_initial_weights, load_policy, runner_config
    from legged_design.workflows.recipes import conditioned_config

    cfg = make_cfg("codesign.conditioned_fine_tune=true", "retrain.design_mass=4.0")
    run_training(cfg)
    train_dir = Path(cfg.run_dir) / "train"
    ckpt = checkpoints(train_dir)[-1]
    c = conditioned_config(cfg)
    assert c.train.init_checkpoint == str(ckpt.resolve()) and c.env.domain_rand.added_mass_range[1] == 4.0
    env = LeggedEnv(c)
    runner = OnPolicyRunner(env, runner_config(c.train), log_dir=None, device="cpu")
    load_initial_weights(runner, env, ckpt, train_dir / "config.yaml")
    base_env = LeggedEnv(cfg)
    base_runner, _ = load_policy(base_env, cfg.train, ckpt)
    obs = env.get_observations()
    base_dim = base_env.obs_policy.dim
    assert env.obs_policy.layout()[-1] == ("spring", 12) and obs["policy"].shape[1] == base_dim + 12
    assert obs["policy"][:, base_dim:].abs().sum() > 0  # designs were drawn
    # the base critic's input: the actor's terms, then friction, added mass and spring (the conditioned one has
    # the spring among the actor's terms)
    sizes = dict(env.obs_critic.layout())
    crit = torch.split(obs["critic"], list(sizes.values()), dim=1)
    by_name = dict(zip(sizes, crit, strict=True))
    base_critic = torch.cat([by_name[n] for n, _ in base_env.obs_critic.layout()], dim=1)
    base_obs = TensorDict({"policy": obs["policy"][:, :base_dim], "critic": base_critic}, batch_size=[env.num_envs])
    with torch.no_grad():
        torch.testing.assert_close(runner.alg.actor(obs), base_runner.alg.actor(base_obs), rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(runner.alg.critic(obs), base_runner.alg.critic(base_obs), rtol=1e-5, atol=1e-5)
    # the new inputs are normalised with the statistics of the drawn designs
    mean = runner.alg.actor.obs_normalizer.mean[base_dim:]
    torch.testing.assert_close(mean, obs["policy"][:, base_dim:].mean(0), rtol=1e-4, atol=1e-5)


def test_a_term_whose_scale_changed_keeps_its_normalised_input_and_a_new_term_starts_at_zero_weight():
    import torch

    from legged_design.rl import _widen_inputs

    gen = torch.Generator().manual_seed(0)
    var = torch.tensor([[0.5, 2.0]])
    state = {"mlp.0.weight": torch.randn(4, 2, generator=gen), "obs_normalizer._mean": torch.tensor([[0.3, -0.2]]),
             "obs_normalizer._var": var, "obs_normalizer._std": var.sqrt()}
    fresh = torch.randn(64, 3, generator=gen)
    out = _widen_inputs(state, [("a", 2, 1.0)], [("a", 2, 4.0), ("b", 1, 1.0)], fresh, "actor")
    x_old = torch.randn(8, 2, generator=gen)
    x_new = torch.cat([4.0 * x_old, torch.randn(8, 1, generator=gen)], dim=1)  # the same state, scaled by 4

    def pre(st: dict, x: torch.Tensor) -> torch.Tensor:
        return ((x - st["obs_normalizer._mean"]) / st["obs_normalizer._std"]) @ st["mlp.0.weight"].T

    torch.testing.assert_close(pre(out, x_new), pre(state, x_old))
    assert torch.all(out["mlp.0.weight"][:, 2] == 0)


def test_a_run_saved_before_a_key_was_added_to_the_schema_resumes_while_the_key_keeps_its_default(make_cfg, tmp_path):
    """A config.yaml written before ``env.observations.policy.<term>.joints`` existed lacks it: resuming with the
    key at its default is allowed, with another value it is refused."""
    cfg = make_cfg()
    OmegaConf.save(cfg, tmp_path / "config.yaml", resolve=True)
    saved = OmegaConf.load(tmp_path / "config.yaml")
    for term in saved.env.observations.policy.values():
        del term["joints"], term["feet"]
    OmegaConf.save(saved, tmp_path / "config.yaml")
    check_resume_config(cfg, tmp_path)
    with pytest.raises(InputError, match=r"env\.observations\.policy\.joint_vel\.joints: \[\] -> \[\"HFE\"\]"):
        check_resume_config(make_cfg("+env.observations.policy.joint_vel.joints=[HFE]"), tmp_path)
