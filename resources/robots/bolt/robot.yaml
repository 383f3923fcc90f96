# Robot description beside bolt.xml: what the MJCF cannot say. Read by legged_design.robots.
name: bolt
mjcf: bolt.xml
base_body: base_link
# Joint order of every array in the project (observations, actions, roll-outs, designs).
joints: [FL_HAA, FL_HFE, FL_KFE, FR_HAA, FR_HFE, FR_KFE]
# Left/right mirror: joint i of the mirrored robot is sign[i] * q[mirror[i]].
# Both HAA axes are +x (not mirrored), so hip roll flips sign; HFE/KFE axes are +y on both legs.
mirror_index: [3, 4, 5, 0, 1, 2]
mirror_sign: [-1, 1, 1, -1, 1, 1]
# Spring design groups (paper Eq. 8-10): one (K, q0) pair per group, given for the first (left) joint; the
# second (right) joint's rest angle is its mirror image, mirror_sign[right] * q0.
spring_groups: {hip_roll: [FL_HAA, FR_HAA], hip_pitch: [FL_HFE, FR_HFE], knee: [FL_KFE, FR_KFE]}
# Standing pose (rad). The hardware's nominal posture (HFE pi/4, KFE -pi/2) puts the whole-body CoM 19 mm
# behind the point feet, so the robot tips back; 4.5 deg more hip flexion (HFE 0.8636) brings the CoM above
# the feet. HAA axis height at this pose: 0.3366 m.
default_joint_pos: {FL_HAA: 0.0, FL_HFE: 0.8636, FL_KFE: -1.570796, FR_HAA: 0.0, FR_HFE: 0.8636, FR_KFE: -1.570796}
nominal_base_height: 0.3366
foot_sensors: [FL_foot_contact, FR_foot_contact]
foot_sites: [FL_FOOT, FR_FOOT]
foot_velocity_sensors: [FL_foot_vel, FR_foot_vel]
# Sensors whose contact with the floor ends an episode (body, hip modules, thighs).
termination_sensors: [base_contact, FL_shoulder_contact, FR_shoulder_contact, FL_thigh_contact, FR_thigh_contact]
# Bodies whose contact is penalised (the same bodies here).
penalised_sensors: [FL_thigh_contact, FR_thigh_contact]
actuator:
  torque_limit: 2.7          # N·m at the joint: Kt 0.025 N·m/A x 9 x 12 A
  torque_constant: 0.025     # N·m/A, motor side
  gear_ratio: 9.0            # two-stage belt 3:1 x 3:1
  phase_resistance: 0.2324751  # Ohm, phase-neutral
  velocity_limit: 69.8       # rad/s at the joint (6 krpm motor setting)
  bus_voltage: 24.0          # V, driver supply
  speed_constant: 300.0      # rpm/V (kV) of the T-Motor Antigravity 4004: back-EMF 60/(2 pi kV) V s/rad
  armature: 0.00036207       # kg·m², 81 x rotor inertia
