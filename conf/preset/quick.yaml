# @package _global_
# Sized for a 2-core CPU.
preset: quick
env:
  num_envs: 1024
train:
  max_iterations: 300
  num_steps_per_env: 24
