# PD on joint angle: tau = kp (0.5 a + q_default - q) - kd qd, |tau| <= 2.7 N·m.
type: P
spring_base: T
action_scale: {HAA: 0.5, HFE: 0.5, KFE: 0.5}
kp: {HAA: 4.0, HFE: 4.0, KFE: 4.0}
kd: {HAA: 0.2, HFE: 0.2, KFE: 0.2}
torque_limit: 2.7
clip_actions: 10.0
