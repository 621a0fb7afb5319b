# The best a ratio-only sporty line could do for the drivability tip-in (issue 22,
# docs/TRADEOFF.md "The ratio-only mode"): hold the engine at 1900 rpm, the knee of
# the 60 % throttle on Table I, at every pedal above zero, so that when the pedal
# steps to 60 % the engine already turns where that throttle gives its most power
# and no inertia is left to pay. Not a line to drive with: it breaks the paper's
# feasibility rule (idle to 1900 rpm in one 5 % step) and burns fuel at every light
# throttle. It measures the bound the engine's part-throttle torque curve sets:
#
#   cvtbench sweep --probability 0,1 --vehicle table1 --control ratio-only \
#       --no-fixed-pedal --calibration examples/ratio_only_tipin_bound.yaml
lines:
  throttle_sporty_engine_speed_rpm: [700, 1900, 1900, 1900, 1900, 1900, 1900, 1900, 1900, 1900, 1900, 1900, 1900, 1990, 2100, 2104, 2187, 2267, 2300, 2300, 2300]
