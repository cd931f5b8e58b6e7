# rowsight default spray boom (load with rowsight.act.spray.load_boom).
#
# Frames: robot frame REP-103 (x forward, y left), metres; times in seconds.
# Each nozzle wets a rectangle on the ground centred on (x_robot_m, y_robot_m): footprint_length_m along
# robot x, footprint_width_m along robot y. The four strips tile 1.2 m across without overlapping.
#
# The boom sits 0.9 m behind the robot origin. The default simulator's camera sees about 1.27 m along x by
# 0.95 m across, centred on the robot origin: driving forward, a plant comes into view ~1.5 m (3.4 s at
# 0.45 m/s) before it reaches the nozzles and leaves the view ~0.24 m before; the planner remembers it.
# The two crop rows at y = ±0.15 m run under the middle of nozzles 1 and 2; nozzles 0 and 3 catch plants
# that stray outwards. Driving backwards the boom leads: only plants already mapped can be sprayed.
valve_open_latency_s: 0.03
valve_close_latency_s: 0.02
min_pulse_s: 0.04
min_gap_s: 0.04
flow_ml_per_s: 5.0
nozzles:
  - {index: 0, x_robot_m: -0.9, y_robot_m: 0.45, footprint_length_m: 0.05, footprint_width_m: 0.3}
  - {index: 1, x_robot_m: -0.9, y_robot_m: 0.15, footprint_length_m: 0.05, footprint_width_m: 0.3}
  - {index: 2, x_robot_m: -0.9, y_robot_m: -0.15, footprint_length_m: 0.05, footprint_width_m: 0.3}
  - {index: 3, x_robot_m: -0.9, y_robot_m: -0.45, footprint_length_m: 0.05, footprint_width_m: 0.3}
