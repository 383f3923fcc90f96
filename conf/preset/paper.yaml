# @package _global_
# The paper's scale: 4096 environments, 1000 iterations (retraining 10 000), 400 BO evaluations, 3 seeds.
preset: paper
env:
  num_envs: 4096
train:
  max_iterations: 1000
  num_steps_per_env: 24
  actor: {hidden_dims: [512, 256, 128]}
  critic: {hidden_dims: [512, 256, 128]}
design:
  bo: {model: saas, budget: 400, num_initial: 20}   # the paper's surrogate: SAAS GP, NUTS, EI
retrain:
  max_iterations: 10000
  seeds: [0, 1, 2]
velocity:
  num_envs: 50
  v_step: 0.1
  v_max: 4.0
cot:
  num_envs: 50
