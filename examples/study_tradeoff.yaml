# The fuel / performance trade-off over p on four drive cycles and two vehicles:
# 4 cycles x 2 vehicles x 5 values of p = 40 cases.
#
#   cvtbench study examples/study_tradeoff.yaml --out out/study_tradeoff
#
# Each case runs the cycle (fuel, summary figures), launches from standstill
# at 100 % and 50 % pedal (0-30 km/h times) and a tip-in (20 % pedal held from
# standstill, then full pedal: the time to 5 km/h more); the trade-off plot and
# the Pareto front use fuel per kWh of wheel work against the tip-in, where the
# sporty line's torque reserve shows (with the pedal as a power demand, both
# lines launch with the same power at half pedal).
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
tradeoff_performance: tipin          # or launch: the 0-30 km/h time at that pedal
