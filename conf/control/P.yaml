# PD on joint angle: tau = kp (action_scale a + q_default - q) - kd qd, within the motor limit of robot.yaml.
# The schema's defaults (legged_design/config/env.py: ControlConfig) are this law.
