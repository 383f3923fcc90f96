# The default input plus the robot's own spring design (K, q0 per joint): the design-conditioned policy's
# actor sees the hardware it runs on (known, like the gait clock); the critic sees it through the policy terms.
policy:
  base_height: {noise: 0.01}
  base_lin_vel: {scale: 2.0, noise: 0.1}
  base_ang_vel: {scale: 0.25, noise: 0.2}
  projected_gravity: {noise: 0.05}
  commands: {scale: 2.0}
  joint_pos: {noise: 0.01}
  joint_vel: {scale: 0.05, noise: 1.5}
  foot_contact: {}
  gait_phase: {}
  last_action: {}
  spring: {}
critic_extra:
  friction: {}
  added_mass: {scale: 0.5}
