# Torque control, as in the paper: tau = action_scale * a, |tau| <= 2.7 N·m.
type: T
spring_base: T
action_scale: {HAA: 1.0, HFE: 1.0, KFE: 1.0}
kp: {HAA: 0.0, HFE: 0.0, KFE: 0.0}
kd: {HAA: 0.0, HFE: 0.0, KFE: 0.0}
torque_limit: 2.7
clip_actions: 10.0
