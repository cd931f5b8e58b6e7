# rowsight arm description (format rowsight-arm, version 1): a serial arm as a DH table (classic
# Denavit-Hartenberg: each joint's frame is Rz(q + theta_offset) Tz(d) Tx(a) Rx(alpha)), then the fixed
# tool transforms from the last joint's frame to the nozzle tip (z = the spray axis).
#
# APPROXIMATE numbers for a 5-DOF arm like paper 001's Igus Robolink (base yaw, shoulder, elbow, wrist
# pitch, wrist roll; about 1.0 m reach). They are not the vendor's data sheet: measure your arm.
# The nozzle is bent 30 degrees off the roll axis, so the roll joint turns the spray direction: with the
# three parallel pitch axes alone the nozzle could only point inside the arm's vertical plane, and a
# nozzle circling a plant must point across it (5 joints: 3 position + 2 direction constraints).
# At q = 0 the arm stands straight up (the shoulder's offset is 90 degrees).
format: rowsight-arm
version: 1
name: robolink-5dof-approx
joints:
  - {name: base_yaw,    d_m: 0.10, a_m: 0.00, alpha_deg: 90, theta_offset_deg: 0,  limits_deg: [-150, 150]}
  - {name: shoulder,    d_m: 0.00, a_m: 0.45, alpha_deg: 0,  theta_offset_deg: 90, limits_deg: [-135, 135]}
  - {name: elbow,       d_m: 0.00, a_m: 0.40, alpha_deg: 0,  theta_offset_deg: 0,  limits_deg: [-165, 165]}
  - {name: wrist_pitch, d_m: 0.00, a_m: 0.00, alpha_deg: 90, theta_offset_deg: 90, limits_deg: [-120, 120]}
  - {name: wrist_roll,  d_m: 0.06, a_m: 0.00, alpha_deg: 0,  theta_offset_deg: 0,  limits_deg: [-170, 170]}
tool:
  - {xyz_m: [0.0, 0.0, 0.0], rpy_deg: [30, 0, 0]}    # the bend
  - {xyz_m: [0.0, 0.0, 0.10], rpy_deg: [0, 0, 0]}    # the nozzle tube to its tip
max_nozzle_speed_mps: 0.30
max_joint_speed_dps: 90
