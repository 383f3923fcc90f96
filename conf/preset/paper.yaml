# @package _global_
# The paper's scale: 4096 environments, 1000 iterations (retraining 10 000), 400 BO evaluations.
preset: paper
env:
  num_envs: 4096
train:
  max_iterations: 1000
  num_steps_per_env: 24
  actor: {hidden_dims: [512, 256, 128]}
  critic: {hidden_dims: [512, 256, 128]}
design:
  bo: {budget: 400, num_initial: 20}
