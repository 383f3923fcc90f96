# The paper's baseline: direct tracking and regularisation terms, no shaping. The posture kernels that the
# pbrs preset uses as potentials are direct rewards here (legged_gym style: a reward per step).
scales:
  tracking_lin_vel: 2.0
  tracking_ang_vel: 1.0
  lin_vel_z: -1.0
  ang_vel_xy: -0.05
  torques: -0.0
  torque_sum: -0.01
  dof_acc: -2.5e-7
  action_rate: -0.01
  feet_air_time: 2.0
  single_stance: 0.5
  phase_contact: 1.0     # feet follow the gait clock (observation gait_phase)
  collision: -1.0
  dof_pos_limits: -1.0
  torque_limits: -0.2
  symmetry: 0.2
  stand_still: -0.5
  termination: -200.0    # × dt = -2 per fall
  orientation_kernel: 1.0
  base_height_kernel: 1.0
  joint_regularization: 0.5
