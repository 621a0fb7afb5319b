# TCU calibration: the controller's gains and limits, edited by hand.
#
# Loaded strictly by ecu.calibration.load_calibration: every key below must be
# present, no other key is accepted, and each value must be an integer within
# the bounds declared in ecu/calibration.py (errors name this file and the
# key).  Units are the raw units of the CAN contract (pedal 0.1 %, ratio
# 0.001, output speed 0.25 rpm), rpm, or milliseconds (multiples of the 10 ms
# step); gains carry their Q format in the name.
#
# The target lines (engine speed over pedal) are not here: `cvtbench
# calibrate` derives them from the vehicle's engine maps into
# ecu/target_lines.yaml, and load_calibration joins the two files.
#
# To try other values without editing this file, pass a YAML with only the
# keys to change, e.g. `cvtbench sim --calibration kp.yaml` with kp.yaml
# holding `pi: {kp_q8: 256}` (same groups and keys as here; a `lines` group
# replaces target lines).

classifier:  # the paper, Sec. III
  window_ms: 3000  # the driver's pedal over the last 3 s is classified
  rise_threshold_raw: 200  # 20 %-points ...
  rise_time_ms: 800  # ... within 0.8 s: sporty
  sporty_pedal_above_raw: 800  # above 80 %: sporty
  economy_pedal_min_raw: 100  # 10 % .. 80 % ...
  economy_pedal_max_raw: 800
  economy_max_change_raw: 100  # ... moving less than 10 %-points over the window: economy
  dwell_ms: 3000  # next selection at least 3 s later

probability:  # p = the share of SPORTY in the driver's classified driving (docs/ARCHITECTURE.md)
  horizon_ms: 120000  # averaged over the last ~2 minutes: a driving style, not the last 3 s window
  block_ms: 1000  # p moves once a second (the share of that second's classified steps in SPORTY)
  initial_raw: 500  # the prior, before the driver's first classified second: half way between the lines
  # 1: a selection counts from when its evidence began, so the 3 s a calm window needs
  # after a sporty episode count as economy (and a sporty selection from the rise's
  # start); 0 counts the mode as selected: a driver sporty 15 % of the time got p 0.21
  backdate: 1

ratio:
  min_raw: 974  # AT range, paper Sec. II
  max_raw: 4714
  rate_limit_raw_per_step: 30  # command: 3.0 /s, the CVT actuator limit of the plant
  target_rate_limit_raw_per_step: 30  # set-point: 3.0 /s, the actuator's own rate (no slower: the line stays reachable)
  initial_raw: 4714  # a CVT rests at the launch ratio
  launch_raw: 4714
  launch_output_speed_raw: 200  # 50 rpm (~0.7 km/h): below it, launch ratio
  # The set-point's engine speed moves toward the line's at most this fast: spinning
  # the engine and CVT input (1.45 kg m^2) up at 1000 rpm/s costs 152 Nm, which the
  # engine request pays on top of P_dem / speed (engine_request.inertia_g_m2). The
  # sporty line's torque reserve after a 20 % pedal press, full load - P_dem / speed,
  # is 144-198 Nm over 5-35 % pedal (946-1302 rpm/s); faster (the actuator's 3 /s
  # is ~5000 rpm/s at 25 km/h) the engine can't pay and the wheels lose torque.
  target_engine_rate_rpm_per_s: 1000  # at p = 1 (sporty)
  # at p = 0 (economy), blended by p. As fast as sporty's for now: at half the rate
  # (500) economy answers a tip-in later and saves more (docs/TRADEOFF.md), but its
  # set-point then lags its line by up to ~450 rpm (p95) at a steady 20 % pedal on
  # Table I, where the tracking tests ask 50
  economy_target_engine_rate_rpm_per_s: 1000
  # With the pedal released (at most 1 %) the set-point's engine speed falls no faster
  # than the engine's own closed-throttle drag slows it and the CVT input: at idle
  # 45.2 Nm (friction 28.2 + pumping 17) over 1.45 kg m^2 = 298 rpm/s, more above.
  # At 1000 rpm/s a lift-off at 2000 rpm had the engine's inertia drive the bus on
  # against the driver's brakes (sporty on Manhattan: 0.21 kWh of its 3.19 kWh of
  # wheel work with the pedal released, now 0.08); slower, the engine brakes a little.
  tipout_engine_rate_rpm_per_s: 300
  tipout_pedal_max_raw: 10

pi:
  kp_q8: 128  # Kp 0.5: the lead does the ramps; P only trims (closed loop ~ 67 ms)
  ki_q16_per_step: 1311  # Ki 2 /s (1311 / 65536 per 10 ms): removes the offset in ~0.5 s
  integral_limit_raw: 500  # the I term corrects at most 0.5 of ratio
  lead_steps: 5  # lead over half the actuator lag (0.05 s of 0.10 s): more amplifies ratio noise

states:
  degraded_hold_ms: 500  # hold the last command through short bus loss
  recovery_qualification_ms: 400  # 0.4 s (~9 supervision timeouts) of clean inputs
  safe_ratio_raw: 2341  # the AT's 2nd gear: launches through the converter

engine:  # protection: no state, fault or input may command what over-speeds or lugs the engine
  max_speed_rpm: 2800  # the governor's high idle (plant_emulator/vehicle_table1.yaml)
  overspeed_margin_rpm: 50  # the command keeps the turbine <= 2750 rpm (fault-free maximum 2698)
  min_speed_rpm: 600  # idle 700 less the idle governor's 100 rpm band (fault-free minimum ~680) ...
  min_speed_above_output_raw: 1100  # ... above 275 rpm output (4 km/h): below it lock-up is off, the converter slips

engine_request:  # TCU_EngineRequest: pedal = power demand, torque = P_dem / engine speed
  # 0 coordinated: the TCU asks the engine for the pedal's power as a torque and the
  # ratio places its speed; 1 ratio-only (the paper's set-up): EngineRequestActive 0,
  # the engine follows the pedal as its throttle and the TCU sets the ratio only
  control_mode: 0
  power_max_10w: 8090  # 80.9 kW, the rated power (Table I) the target lines are drawn for
  min_speed_rpm: 500  # divide by at least 500 rpm: below idle the request is far above full load anyway
  # the demand map x (1 + k (1 - x)) of the rated power, k blended by p: economy
  # linear, sporty progressive (60 % pedal asks 80 % of the power at k 0.85)
  sporty_progression_pct: 85
  economy_progression_pct: 0
  # The engine and the CVT input spin with the ratio: the request adds J x the
  # engine-speed change the set-point commands (through the actuator's 0.1 s lag),
  # so a ratio change is paid by the engine, not taken from the wheels.
  inertia_g_m2: 1450  # 1.2 (engine) + 0.25 (CVT input) kg m^2, plant_emulator/vehicle_*.yaml

plausibility:  # cross-checks of frames whose CRC and counter are right
  output_per_vehicle_speed_q12: 11315  # 69.0588 rpm per km/h (10.544 / 0.405 m): x 0.04 / 0.25 x 4096
  output_speed_tolerance_raw: 200  # 50 rpm (0.7 km/h); fault-free: within the signals' resolution
  engine_speed_below_rpm: 300  # overrun: engine at most 300 rpm below the turbine (fault-free 21)
  engine_speed_above_rpm: 2000  # drive: converter slip up to stall (~1850 rpm at 0 km/h)
  # actual ratio vs command: the commands through a model of the plant's CVT actuator
  # (plant_emulator/vehicle_table1.yaml cvt: time_constant_s 0.10, max_ratio_rate_per_s 3.0)
  actuator_time_constant_ms: 100  # first-order lag, 0.1 s
  actuator_rate_limit_raw_per_step: 30  # 3.0 /s (0.001 per 10 ms step)
  ratio_delay_ms: 80  # transport delay, command out to ratio back: 0 .. 8 steps (bus, phases, jitter)
  ratio_tolerance_raw: 50  # actual ratio within 0.05 of the band the model gives for those delays
  debounce_ms: 30  # 3 steps in a row: DEGRADED within 30 ms of a lasting fault
  ratio_debounce_ms: 30  # the same for the ratio check
  max_output_speed_rise_raw_per_step: 25  # 2.5 m/s2 at the wheel (full-pedal launch peaks at 2.23)
  # Physics (docs/FAULTS.md): each speed moves from its last plausible value no faster
  # than the bus can accelerate or brake, so a lie that jumps (0, 0.6 x, 2 x, a replay)
  # fails at once, and one that stays consistent across signals can open the ratio
  # window only as fast as the vehicle could really slow down. Output speed raw
  # (0.25 rpm) per 10 ms step; 10 raw/step = 1.0 m/s2 (69.06 rpm per km/h).
  speed_rise_max_raw_per_step: 30  # 3.0 m/s2: the full-pedal launch peaks at 2.95 (one step)
  coast_fall_max_raw_per_step: 6  # 0.6 m/s2 brake released: cycles' worst 0.41 (tip-out at the launch ratio)
  brake_fall_max_raw_per_step: 65  # + 6.5 m/s2 x brake: the service brake's 0.6 g (5.9 m/s2) at full pedal
  speed_step_tolerance_raw: 12  # 3 rpm (0.04 km/h): the vehicle speed's 0.01 km/h is 2.8 raw
  engine_speed_rate_max_rpm_per_step: 100  # 10000 rpm/s: the actuator's 3 /s x 2800 rpm is 84 rpm/step
  engine_speed_step_tolerance_rpm: 20
  # a lost or late frame repeats its values until the receive timeout: one message
  # alone may be up to 10 cycles old while the other is fresh (dbc/receive.py
  # SINGLE_TIMEOUT_CYCLES); the next one has moved that many steps' worth
  # (drop:0.2 on cbd_bus: PLANT_Driver lost 6 times in a row at 89.6 s)
  sample_hold_ms: 100

neutral_at_stop:  # the forward clutch released at standstill (city-bus transmissions' neutral at stop)
  enabled: 1
  brake_min_raw: 50  # the brake at least 5 % (the driver model holds 30 % at stops) ...
  pedal_max_raw: 10  # ... the pedal released (at most 1 %) ...
  output_speed_max_raw: 8  # ... and the output at most 2 rpm (0.03 km/h): standing
  # ... while the driver's share of sporty driving p is at most 50 %: a sporty driver's
  # stops keep the drive engaged, so a launch from the brake needs no clutch fill (the
  # idle in drive costs ~6 % more fuel on Manhattan: docs/TRADEOFF.md); once released
  # at a stop, the clutch stays released till the stop ends
  probability_max_raw: 500
  delay_ms: 1000  # so for 1 s: not at every crawl in traffic
  fill_ms: 300  # the clutch's fill time (plant_emulator/vehicle_*.yaml cvt.forward_clutch_fill_s): engine at idle till it bites
