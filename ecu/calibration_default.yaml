# TCU calibration, written by `cvtbench calibrate` (do not edit by hand:
# change the vehicle or tools/commands/calibrate.py and regenerate).
# Lines: engine speed (rpm) over pedal (raw 0.1 %), from the engine maps of
# vehicle_table1.yaml: sporty = lowest speed with the requested power P = pedal x rated
# power at <= 0.6 of full-load torque; economy = least fuel rate for P;
# both made feasible (idle..governor, monotone, <= 300 rpm per 5 % pedal).
lines:
  pedal_breakpoints_raw: [0, 50, 100, 150, 200, 250, 300, 350, 400, 450, 500, 550, 600, 650, 700, 750, 800, 850, 900, 950, 1000]
  sporty_engine_speed_rpm: [700, 700, 700, 725, 850, 970, 1085, 1210, 1335, 1485, 1675, 1932, 2232, 2300, 2300, 2300, 2300, 2300, 2300, 2300, 2300]
  economy_engine_speed_rpm: [700, 700, 700, 700, 700, 725, 800, 900, 945, 1015, 1085, 1160, 1235, 1305, 1395, 1485, 1580, 1685, 1815, 1990, 2290]
classifier:
  window_ms: 3000
  rise_threshold_raw: 200
  rise_time_ms: 800
  sporty_pedal_above_raw: 800
  economy_pedal_min_raw: 100
  economy_pedal_max_raw: 800
  economy_max_change_raw: 100
  dwell_ms: 3000
probability:
  time_constant_ms: 1500
  initial_raw: 500
ratio:
  min_raw: 974
  max_raw: 4714
  rate_limit_raw_per_step: 30
  target_rate_limit_raw_per_step: 20
  initial_raw: 4714
  launch_raw: 4714
  launch_output_speed_raw: 200
pi:
  kp_q8: 128
  ki_q16_per_step: 1311
  integral_limit_raw: 500
  lead_steps: 5
states:
  degraded_hold_ms: 500
  recovery_qualification_ms: 400
  safe_ratio_raw: 2341
