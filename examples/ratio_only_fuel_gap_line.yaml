# A ratio-only sporty line that reaches the 5 % fuel gap on Table I (issue 22,
# docs/TRADEOFF.md "The ratio-only fuel gap on Table I"), and what it costs:
# the highest feasible line (each 5 % throttle step the largest rise
# ecu.lines.max_rise_rpm allows) up to 35 %, held at 2025 rpm from 40 to 60 %
# (above the 60 % throttle's knee, 1900 rpm), the shipped knees above that.
# Economy then saves 5.1 % per positive wheel kWh on Manhattan, but sporty's
# tip-in to 60 % is 2.7 % slower than economy's. Not shipped: the gap comes from
# sporty burning more, not from economy saving.
#
#   cvtbench sweep --probability 0,1 --vehicle table1 --control ratio-only \
#       --no-fixed-pedal --calibration examples/ratio_only_fuel_gap_line.yaml
lines:
  throttle_sporty_engine_speed_rpm: [700, 700, 727, 964, 1217, 1453, 1667, 1857, 2025, 2025, 2025, 2025, 2025, 2025, 2100, 2104, 2187, 2267, 2300, 2300, 2300]
