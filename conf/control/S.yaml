# Spring (PEA) + base law: tau_motor from the base law (T as in the paper, or P), plus the passive spring
# tau_spring = -K (q - q0) on the measured joint angle. The spring comes from control.spring.theta_file
# (a design/<mass>/theta.json) or from the per-joint maps below.
defaults:
  - T
  - _self_
type: S
spring_base: T
spring:
  theta_file: ""
  stiffness: {HAA: 0.0, HFE: 0.0, KFE: 0.0}
  rest_angle: {FL_HAA: 0.0, FR_HAA: 0.0, HFE: 0.0, KFE: 0.0}
