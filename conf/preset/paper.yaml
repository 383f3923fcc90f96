# @package _global_
# The paper's scale: 4096 environments, 1000 iterations (retraining 10 000), wider networks, 400 BO evaluations,
# 50 robots per evaluated command, payload in 0.25 kg steps. Sizes only: the method is the schema's, as in every
# preset (the paper's own surrogate is design.bo.model=saas).
preset: paper
env:
  num_envs: 4096
train:
  max_iterations: 1000
  actor: {hidden_dims: [512, 256, 128]}
  critic: {hidden_dims: [512, 256, 128]}
design:
  bo: {budget: 400, num_initial: 20}
retrain:
  max_iterations: 10000
velocity:
  num_envs: 50
  v_step: 0.1
payload:
  num_envs: 50
  mass_step: 0.25
