name: go1_quick
run_dir: runs/go1_quick
run_set:
  dirs: []
  allow_differences: []
seed: 0
robot:
  name: go1
  path: ''
sim:
  backend: mujoco_batch
  device: cpu
  nconmax: 0
  njmax: 0
env:
  num_envs: 1024
  num_threads: 0
  sim_dt: 0.005
  decimation: 2
  episode_length_s: 10.0
  curriculum_interval: 250
  gait_frequency: 1.5
  observations:
    policy:
      base_height:
        scale: 1.0
        noise: 0.01
        joints: []
        feet: []
      base_lin_vel:
        scale: 2.0
        noise: 0.1
        joints: []
        feet: []
      base_ang_vel:
        scale: 0.25
        noise: 0.2
        joints: []
        feet: []
      projected_gravity:
        scale: 1.0
        noise: 0.05
        joints: []
        feet: []
      commands:
        scale: 2.0
        noise: 0.0
        joints: []
        feet: []
      joint_pos:
        scale: 1.0
        noise: 0.01
        joints: []
        feet: []
      joint_vel:
        scale: 0.05
        noise: 1.5
        joints: []
        feet: []
      foot_contact:
        scale: 1.0
        noise: 0.0
        joints: []
        feet: []
      gait_phase:
        scale: 1.0
        noise: 0.0
        joints: []
        feet: []
      last_action:
        scale: 1.0
        noise: 0.0
        joints: []
        feet: []
    critic_extra:
      friction:
        scale: 1.0
        noise: 0.0
        joints: []
        feet: []
      added_mass:
        scale: 0.5
        noise: 0.0
        joints: []
        feet: []
      spring:
        scale: 1.0
        noise: 0.0
        joints: []
        feet: []
    add_noise: true
    noise_level: 1.0
    clip: 100.0
  commands:
    resampling_time_s: 5.0
    heading_command: false
    ranges:
      lin_vel_x:
      - -0.5
      - 1.0
      lin_vel_y:
      - -0.4
      - 0.4
      ang_vel_yaw:
      - -1.0
      - 1.0
      heading:
      - -3.14159
      - 3.14159
    standing_fraction: 0.1
    turning_fraction: 0.1
    turning_min_yaw_rate: 0.3
    small_command_threshold: 0.1
    curriculum: false
    curriculum_threshold: 0.57
    curriculum_step: 0.25
    curriculum_base_fraction: 0.25
    max_lin_vel_x: 2.0
    min_lin_vel_x: -1.0
  init:
    joint_pos_noise: 0.1
    base_lin_vel: 0.1
    base_ang_vel: 0.1
    spawn_clearance: 0.002
    random_gait_phase: false
  terminations:
    terms:
    - illegal_contact
    - bad_orientation
    - base_too_low
    params: {}
    contact: true
    max_tilt: 1.0
    min_base_height: null
  events:
    terms:
    - spawn_state
    - friction
    - added_mass
    - spring_design
    - spawn_on_floor
    - push
    params: {}
  domain_rand:
    randomize_friction: true
    friction_range:
    - 0.5
    - 1.25
    added_mass_range:
    - 4.0
    - 4.0
    added_mass_curriculum: false
    added_mass_curriculum_mode: per_robot
    added_mass_start: 0.0
    added_mass_step: 2.0
    added_mass_promote_terms:
    - tracking_lin_vel
    - tracking_ang_vel
    added_mass_below_fraction: 0.25
    added_mass_above_fraction: 0.0
    added_mass_init_max: 4.0
    push_robots: true
    push_interval_s: 8.0
    max_push_vel_xy: 0.3
  design_rand:
    enabled: false
    zero_fraction: 0.2
control:
  type: P
  spring_base: T
  action_scale: {}
  kp: {}
  kd: {}
  torque_limit: null
  motor_envelope: true
  clip_actions: 10.0
  spring:
    theta_file: ''
    stiffness: {}
    rest_angle: {}
rewards:
  scales:
    tracking_lin_vel: 2.0
    tracking_ang_vel: 1.0
    lin_vel_z: -1.0
    ang_vel_xy: -0.05
    torques: -0.0
    torque_sum: -0.001
    dof_acc: -2.5e-07
    action_rate: -0.01
    feet_air_time: 2.0
    single_stance: 0.5
    phase_contact: 1.0
    collision: -1.0
    dof_pos_limits: -1.0
    torque_limits: -0.2
    symmetry: 0.2
    stand_still: -0.5
    termination: -200.0
  potentials:
    orientation_kernel: 2.0
    base_height_kernel: 2.0
    joint_regularization: 1.0
  params:
    symmetry:
      mirror:
      - hip_joint
      antiphase:
      - thigh_joint
    joint_regularization:
      deviation:
      - hip_joint
      mirror:
      - hip_joint
      antiphase:
      - thigh_joint
  pbrs_gamma: 1.0
  only_positive_rewards: false
  tracking_sigma: 0.1
  tracking_ang_sigma: 0.25
  step_at_zero_command: false
  kernel_sigma: 0.5
  base_height_target: null
  feet_air_time_target: 0.25
  soft_dof_pos_limit: 0.9
  soft_torque_limit: 0.9
  max_contact_force: 50.0
train:
  max_iterations: 100
  num_steps_per_env: 24
  save_interval: 25
  init_at_random_ep_len: true
  torch_threads: 0
  device: null
  algorithm:
    class_name: PPO
    learning_rate: 0.001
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
    hidden_dims:
    - 128
    - 128
    activation: elu
    obs_normalization: true
    distribution_cfg:
      class_name: GaussianDistribution
      init_std: 0.5
      std_type: scalar
  critic:
    class_name: MLPModel
    hidden_dims:
    - 128
    - 128
    activation: elu
    obs_normalization: true
    distribution_cfg: null
  resume: true
  init_checkpoint: /work/pipe_go1/runs/go1_quick/train/model_449.pt
task:
  max_fall_rate: 0.05
  walk_speed_tolerance: 0.5
  walk_min_speed: 0.1
  walk_max_lateral_speed: 0.15
  walk_max_yaw_rate: 0.3
  turn_min_fraction: 0.5
  stand_max_speed: 0.1
  stand_max_yaw_rate: 0.2
stats:
  bootstrap_resamples: 10000
  bootstrap_seed: 0
selection:
  num_envs: 50
  duration_s: 10.0
  settle_s: 1.0
  enabled: true
  commands:
  - walk_0.5
  added_mass: 0.0
  max_candidates: 4
  seed_offset: 1000
play:
  num_envs: 50
  duration_s: 10.0
  settle_s: 2.0
  stage: train
  commands:
  - - 0.3
    - 0.0
    - 0.0
  - - 0.6
    - 0.0
    - 0.0
  - - 0.0
    - 0.0
    - 0.5
  added_mass: 0.0
  video: true
  video_seconds: 6.0
  export: true
  checkpoint: ''
rollout:
  num_envs: 50
  duration_s: 10.0
  settle_s: 1.0
  masses:
  - 0.0
  - 4.0
  - 8.0
  - 12.0
  command:
  - 0.5
  - 0.0
  - 0.0
  record_every_substep: true
  torque_limit: null
  checkpoint: ''
  fine_tune_iterations: 100
  fine_tune_rounds: 2
  spring_continuation: true
  max_fall_rate: 0.05
  force: true
  selection_commands:
  - walk_0.5
design:
  added_mass: null
  bounds: {}
  objective:
    alpha: 0.1
    energy_model: positive
    robust_quantile: 0.99
    robust_mode: per_joint
    joule_factor: 1.0
    dtype: float32
    chunk_size: 256
    device: cpu
    k_intervals: 64
  bo:
    model: composite
    space: stiffness_preload
    num_initial: 10
    budget: 20
    q: 1
    seed: 0
    warmup_steps: 256
    num_samples: 128
    thinning: 16
    max_tree_depth: 6
    jax_clear_every: 8
    num_restarts: 10
    raw_samples: 512
    noise_variance_rel: 1.0e-05
    log_transform: true
    lhs_optimization: null
    eval_batch_size: 1
    progress: true
    tensorboard: true
    resume: true
    torch_threads: 1
  grid_resolution: 20
  masses:
  - 4.0
  - 8.0
  - 12.0
  closed_loop:
    enabled: false
    robots: 16
    candidates: 4
    duration_s: 5.0
    settle_s: 1.0
    fall_penalty: 20.0
    policy: recorded
    model: saas
retrain:
  design_mass: 8.0
  theta_file: ''
  base_run: ''
  variants:
  - pea
  - baseline
  seeds:
  - 0
  - 1
  - 2
  max_iterations: 200
  max_lin_vel_x: 4.0
  fine_tune: true
  mass_below_fraction: 0.25
  mass_above_fraction: 0.0
  mass_curriculum: false
pool:
  workers: 2
  threads: 1
velocity:
  num_envs: 20
  duration_s: 10.0
  settle_s: 2.0
  v_min: 0.0
  v_max: 4.0
  v_step: 0.2
  masses:
  - 0.0
  - 8.0
  envelope_off_masses:
  - 0.0
cot:
  num_envs: 50
  duration_s: 10.0
  settle_s: 2.0
  velocities:
  - 0.25
  - 0.5
  - 0.75
  - 1.0
  masses:
  - 0.0
  - 4.0
  - 8.0
  - 12.0
statics:
  masses:
  - 0.0
  - 5.0
  - 10.0
  - 15.0
  - 20.0
  - 30.0
  - 40.0
  friction: 1.0
  design_file: ''
  swing_clearance: 0.02
  max_base_tilt: 1.0
  knee_flexion_min: 0.0
  foot_separation_min: 0.05
  random_starts: 2
payload:
  num_envs: 20
  duration_s: 10.0
  settle_s: 2.0
  max_mass: 16.0
  mass_step: 2.0
  commands:
  - stand
  - walk_0.5
  - turn_0.5
  required:
  - stand
  - walk_0.5
  - turn_0.5
budget:
  every: 50
  velocity_envelope_off: false
codesign:
  max_rounds: 3
  fine_tune_iterations: 100
  tolerance: 0.05
  methods:
  - replay
  - closed_loop
  - codesign_loop
  eval_seeds:
  - 100
  - 101
  - 102
  prediction_designs: 8
  map_resolution: 5
  map_robots: 8
  map_masses: []
  conditioned_fine_tune: true
  conditioned_iterations: 0
preset: quick
