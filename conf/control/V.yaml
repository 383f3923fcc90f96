# Velocity PD: tau = kp (a_s - qd) - kd (qd - qd_prev) / dt, computed between physics substeps.
type: V
action_scale: {HAA: 2.0, HFE: 2.0, KFE: 2.0}
kp: {HAA: 0.5, HFE: 0.5, KFE: 0.5}
kd: {HAA: 0.0005, HFE: 0.0005, KFE: 0.0005}
