# @package _global_
# Sized for a 2-core CPU (aim: the whole pipeline within 90 minutes; measured wall time in docs/RESULTS.md).
preset: quick
env:
  num_envs: 1024
train:
  max_iterations: 450
  num_steps_per_env: 24
  torch_threads: 0   # every core for the PPO update: the simulator waits while torch works (docs/RESULTS.md, PPO threads)
selection:
  enabled: true   # each training run's later stages use its latest checkpoint that stands, walks and turns (analysis/selection.py)
rollout:
  num_envs: 50
  duration_s: 10.0
  masses: [0.0, 0.5, 1.0, 2.0, 3.0]   # +0.5 kg first: no policy without a spring walks slowly, stands or turns at +1 kg (docs/RESULTS.md)
  fine_tune_iterations: 100   # one policy per added mass, each from the next lighter one
  fine_tune_rounds: 2         # a mass whose fine-tune walks within the selection bound nowhere trains on once
  spring_continuation: true   # +2 and +3 kg walk with the spring designed for the lighter mass (statics: no gait without)
  force: true   # the quick budget's per-mass policies may fall above rollout.max_fall_rate; such files are marked forced
design:
  bo: {budget: 20, num_initial: 10, warmup_steps: 256, num_samples: 128, thinning: 16}
retrain:
  # fine-tuned from the trained policy (PEA and baseline alike), with the added mass up to the design mass and the
  # forward-velocity curriculum: three seeds per variant fit the 90-minute budget only this way (from scratch: retrain.fine_tune=false)
  fine_tune: true
  max_iterations: 200
  seeds: [0, 1, 2]
velocity:
  num_envs: 20
  v_step: 0.2
  v_max: 4.0    # the retraining curriculum's ceiling; a maximum at the top command is flagged as censored
cot:
  num_envs: 50
payload:
  num_envs: 20
  mass_step: 0.5
