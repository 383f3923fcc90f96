# Flat ground, velocity commands, 100 Hz policy on 200 Hz physics (the paper's rates).
num_envs: 1024
num_threads: 0
sim_dt: 0.005
decimation: 2
episode_length_s: 10.0     # short episodes: more start-ups, where robots fell (docs/RESULTS.md, training)
gait_frequency: 1.5
curriculum_interval: 250
commands:
  resampling_time_s: 5.0
  heading_command: false
  ranges:
    lin_vel_x: [-0.3, 0.8]
    lin_vel_y: [-0.3, 0.3]
    ang_vel_yaw: [-1.0, 1.0]
    heading: [-3.14159, 3.14159]
  standing_fraction: 0.1   # stand still ...
  turning_fraction: 0.1    # ... and turn in place, at every mass
  turning_min_yaw_rate: 0.3
  small_command_threshold: 0.1
  curriculum: false    # the base policy learns a fixed range; retraining turns it on to push v_x up
  curriculum_threshold: 0.57  # legged_gym's 0.8 at σ = 0.25 allows a mean squared error of 0.056 (m/s)²; the
  #                              same tolerance at σ = 0.1 is exp(-0.056/0.1) = 0.57
  curriculum_step: 0.25
  curriculum_base_fraction: 0.25   # forward commands still drawn from ranges.lin_vel_x (keeps slow walking)
  max_lin_vel_x: 1.5
  min_lin_vel_x: -0.5
init:
  joint_pos_noise: 0.1
  base_lin_vel: 0.1
  base_ang_vel: 0.1
  spawn_clearance: 0.002
  random_gait_phase: false   # every episode starts its gait clock at 0: one start-up motion to learn
terminations:
  contact: true
  max_tilt: 1.0
  min_base_height: 0.15
domain_rand:
  randomize_friction: true
  friction_range: [0.5, 1.25]
  # kg on the base, per episode, from per-robot levels (envs/curriculum.py): a robot moves up 0.5 kg after an
  # episode it tracked (forward and yaw) without falling and down after a fall, so every robot trains at the
  # payload it can carry.
  added_mass_range: [0.0, 3.5]
  added_mass_curriculum: true
  added_mass_curriculum_mode: per_robot
  added_mass_start: 0.0
  added_mass_step: 0.5
  added_mass_promote_terms: [tracking_lin_vel, tracking_ang_vel]   # promoted only if it also turned as asked
  added_mass_init_max: 1.0
  # a quarter of the episodes draw from anywhere below the level's top: without it the robots promoted to
  # 1-3 kg leave the light payloads untrained, and the policy falls at 0 kg
  added_mass_below_fraction: 0.25
  push_robots: true
  push_interval_s: 8.0
  max_push_vel_xy: 0.3
