# @package _global_
# Sized for a 2-core CPU (aim: the whole pipeline within 90 minutes; measured wall time in docs/RESULTS.md).
# The schema's defaults (legged_design/config/) are this size; the presets change sizes only, never the method.
preset: quick
