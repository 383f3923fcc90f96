# @package _global_
# Smoke-test size for tests and CI: every code path of the method in seconds (sizes only).
preset: tiny
env:
  num_envs: 16
train:
  max_iterations: 2
  num_steps_per_env: 8
  save_interval: 1
selection:
  num_envs: 2
  duration_s: 0.3
  settle_s: 0.1
  max_candidates: 2
play:
  num_envs: 4
  duration_s: 0.5
  settle_s: 0.1
  video_seconds: 0.3
rollout:
  num_envs: 4
  duration_s: 0.5
  settle_s: 0.1
  fine_tune_iterations: 1
design:
  bo: {budget: 6, num_initial: 4, num_restarts: 2, raw_samples: 32}
retrain:
  max_iterations: 1
velocity:
  num_envs: 2
  duration_s: 0.3
  settle_s: 0.1
  v_max: 0.4
cot:
  num_envs: 2
  duration_s: 0.3
  settle_s: 0.1
  velocities: [0.3, 0.6]
  masses: [0.0, "${retrain.design_mass}"]
payload:
  num_envs: 2
  duration_s: 0.3
  settle_s: 0.1
  max_mass: 0.5
  mass_step: 0.25
statics:
  masses: [0.0, "${retrain.design_mass}"]
  random_starts: 0
codesign:
  max_rounds: 2
  fine_tune_iterations: 1
  map_resolution: 2
  map_robots: 1
