# Spring on top of the PD law (control type S with base law P).
defaults:
  - P
  - _self_
type: S
spring_base: P
spring:
  theta_file: ""
  stiffness: {HAA: 0.0, HFE: 0.0, KFE: 0.0}
  rest_angle: {FL_HAA: 0.0, FR_HAA: 0.0, HFE: 0.0, KFE: 0.0}
