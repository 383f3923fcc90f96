# @package _global_
# ODRI Bolt (resources/robots/bolt/): the robot's task tunings, beside the schema's defaults. What Bolt is (joints,
# feet, motors, gains, default pose, base heights, gait) is its robot.yaml; this file says how it is trained.
robot:
  name: bolt
env:
  commands:
    ranges:
      lin_vel_x: [-0.3, 0.8]    # m/s: a 0.34 m tall biped
      lin_vel_y: [-0.3, 0.3]
    max_lin_vel_x: 1.5          # ceiling of the forward command curriculum
    min_lin_vel_x: -0.5
  terminations:
    min_base_height: 0.15       # m: the base at 45 % of its standing height has fallen
  domain_rand:
    added_mass_range: [0.0, 3.5]  # kg of payload, on a 1.3 kg robot
# Where Bolt is measured and designed: added base masses [kg] and the commands its policies are judged on.
retrain:
  design_mass: 3.0              # the design PEA is retrained and measured with
design:
  masses: [1.0, 2.0, 3.0]       # one design per mass: Table I
rollout:
  masses: [0.0, 0.5, 1.0, 2.0, 3.0]   # +0.5 kg first: no spring-less policy bridges 0 -> +1 kg (docs/RESULTS.md)
  selection_commands: [walk_0.3, walk_0.5]
selection:
  commands: [walk_0.3, stand, turn_0.5]
payload:
  max_mass: 4.0
  mass_step: 0.5
  commands: [stand, walk_0.3, walk_0.6, turn_0.5]
  required: [stand, walk_0.3, turn_0.5]
cot:
  masses: [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
statics:
  masses: [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 3.25, 3.5, 3.75, 4.0]
# A point-foot biped balances by stepping: the gait terms ask for the clock's gait at a zero command too. The
# paper's symmetry (Eq. 5) and the PBRS joint potential compare hip roll (mirror image: q_R = -q_L) and hip pitch
# (antiphase about the default pose while walking); the knees are left free.
rewards:
  step_at_zero_command: true
  params:
    symmetry: {mirror: [HAA], antiphase: [HFE]}
    joint_regularization: {deviation: [HAA], mirror: [HAA], antiphase: [HFE]}
