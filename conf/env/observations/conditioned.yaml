# The default input plus the robot's own spring design (K, q0 per joint): the design-conditioned policy's
# actor sees the hardware it runs on (known, like the gait clock); the critic sees it through the policy terms.
policy:
  base_height: {scale: 1.0, noise: 0.01}
  base_lin_vel: {scale: 2.0, noise: 0.1}
  base_ang_vel: {scale: 0.25, noise: 0.2}
  projected_gravity: {scale: 1.0, noise: 0.05}
  commands: {scale: 2.0, noise: 0.0}
  joint_pos: {scale: 1.0, noise: 0.01}
  joint_vel: {scale: 0.05, noise: 1.5}
  foot_contact: {scale: 1.0, noise: 0.0}
  gait_phase: {scale: 1.0, noise: 0.0}
  last_action: {scale: 1.0, noise: 0.0}
  spring: {scale: 1.0, noise: 0.0}
critic_extra:
  friction: {scale: 1.0}
  added_mass: {scale: 0.5}
add_noise: true
noise_level: 1.0
clip: 100.0
