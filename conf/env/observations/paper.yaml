# The paper's 33 observations (base pose and velocity, joints, commands, contacts, gravity) + previous action 6.
policy:
  base_pos: {scale: 1.0, noise: 0.0}
  base_quat: {scale: 1.0, noise: 0.0}
  base_lin_vel: {scale: 2.0, noise: 0.0}
  base_ang_vel: {scale: 0.25, noise: 0.0}
  joint_pos: {scale: 1.0, noise: 0.0}
  joint_vel: {scale: 0.05, noise: 0.0}
  commands: {scale: 2.0, noise: 0.0}
  foot_contact: {scale: 1.0, noise: 0.0}
  projected_gravity: {scale: 1.0, noise: 0.0}
  last_action: {scale: 1.0, noise: 0.0}
critic_extra:
  friction: {scale: 1.0}
  added_mass: {scale: 0.5}
  spring: {scale: 1.0}
add_noise: false   # "with their respective scales and no noise"
noise_level: 1.0
clip: 100.0
