# rsl_rl OnPolicyRunner + PPO (rsl-rl-lib 6.x). Sizes are set by the preset.
max_iterations: 300
num_steps_per_env: 24
save_interval: 50
init_at_random_ep_len: true
torch_threads: 1
algorithm:
  class_name: PPO
  learning_rate: 1.0e-3
  num_learning_epochs: 5
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.99
  lam: 0.95
  value_loss_coef: 1.0
  entropy_coef: 0.01
  max_grad_norm: 1.0
  schedule: adaptive
  desired_kl: 0.01
  use_clipped_value_loss: true
  symmetry_cfg: null
actor:
  class_name: MLPModel
  hidden_dims: [128, 128]
  activation: elu
  obs_normalization: true
  distribution_cfg: {class_name: GaussianDistribution, init_std: 0.5, std_type: scalar}
critic:
  class_name: MLPModel
  hidden_dims: [128, 128]
  activation: elu
  obs_normalization: true
  distribution_cfg: null
resume: true
init_checkpoint: ""
