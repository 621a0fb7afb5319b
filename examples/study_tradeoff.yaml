# The fuel / performance trade-off over p on four drive cycles and two vehicles:
# 4 cycles x 2 vehicles x 5 values of p = 40 cases.
#
#   cvtbench study examples/study_tradeoff.yaml --out out/study_tradeoff
#
# Each case runs the cycle (fuel, summary figures) and launches from standstill
# at 100 % and 50 % pedal (0-30 km/h times); the trade-off plot and the Pareto
# front use fuel per kWh of wheel work against the 0-30 km/h time at 50 %
# pedal, where the sporty and economy lines lie furthest apart.
# Keys: docs/OUTPUTS.md, "cvtbench study". Paths are relative to this file.
name: tradeoff
cycles: [manhattan_bus, cbd_bus, nycc, new_york_bus]
vehicles:
  - table1
  - overdrive                          # built-in: the CVT's range widened to 0.5 .. 4.714
                                       # (the TCU's ratio limits follow the vehicle)
p: [0, 0.25, 0.5, 0.75, 1]
launch_pedal_pct: [100, 50]
tradeoff_launch_pedal_pct: 50
