# @package _global_
# The synthetic test robot's task tunings (tests/robots/strider/), found with
# hydra.searchpath=[file://<repository>/tests/robots/conf] robot=strider.
robot:
  name: strider
  path: ${hydra:runtime.cwd}/tests/robots/strider
env:
  commands:
    ranges:
      lin_vel_x: [-0.3, 0.6]
      lin_vel_y: [-0.2, 0.2]
  domain_rand:
    added_mass_range: [0.0, 2.0]
retrain: {design_mass: 2.0}
selection: {commands: [walk_0.3, stand, turn_0.5]}
payload: {max_mass: 3.0, mass_step: 0.5, commands: [stand, walk_0.3, turn_0.5]}
# No left/right pair flips sign (every axis is +y): the symmetry terms compare the hips in antiphase.
rewards:
  step_at_zero_command: true
  params:
    symmetry: {antiphase: [hip]}
    joint_regularization: {antiphase: [hip]}
