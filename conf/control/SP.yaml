# Spring on top of the PD law (control type S with base law P).
defaults:
  - P
  - _self_
type: S
spring_base: P
