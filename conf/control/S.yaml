# Spring (PEA) + base law: tau_motor from the base law (T as in the paper), plus the passive spring
# tau_spring = -K (q - q0) on the measured joint angle. The spring comes from control.spring.theta_file
# (a design/<mass>/theta.json) or from control.spring.stiffness / rest_angle.
defaults:
  - T
  - _self_
type: S
