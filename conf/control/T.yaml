# Torque control, as in the paper: tau = action_scale * a, within the motor limit of robot.yaml.
type: T
action_scale: {HAA: 1.0, HFE: 1.0, KFE: 1.0}
kp: {HAA: 0.0, HFE: 0.0, KFE: 0.0}
kd: {HAA: 0.0, HFE: 0.0, KFE: 0.0}
