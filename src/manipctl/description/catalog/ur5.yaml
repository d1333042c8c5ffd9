# ur5: the six-joint Universal Robots UR5 (CB series) from its URDF, with DC motor drives.
#
# Provenance of every number (SI units):
#   Kinematics, link masses, COMs and inertias, joint-angle limits (+-2 pi) and joint-velocity limits
#     (3.15 rad/s shoulder/elbow, 3.2 rad/s wrists): ur_description/urdf/ur5_robot.urdf of the
#     example-robot-data package (6.0.0; after ros-industrial's universal_robot ur_description),
#     read as it is; the chain base_link -> tool0 (the tool flange). The URDF's transmissions give
#     mechanicalReduction 1 (placeholders), so every gear ratio below is the robot file's.
#   Published (Universal Robots UR5 technical specifications): payload 5 kg; joint speeds 180 deg/s
#     (= the URDF's ~3.15 rad/s); 48 V DC joint supply (voltage_limit 48 V).
#   ASSUMED, not published by Universal Robots, each chosen to be consistent with the published
#     ratings: gear ratio 101 on every joint (a common strain-wave (harmonic) gear ratio of that size);
#     motors of the large joints (base, shoulder, elbow; 150 N m rated joint torque in the URDF):
#     J_m = 4.0e-5 kg m^2, K_a = K_b = 0.13 N m/A (150 N m / 101 / 0.13 = 11.4 A; back-emf at
#     3.15 rad/s x 101 = 41 V < 48 V), R_a = 0.4 ohm (11.4 A x 0.4 ohm + 41 V < 48 V), L_a = 0.4 mH
#     (1 ms electrical time constant), B_m = 1.0e-4 N m s/rad; motors of the wrists (28 N m):
#     J_m = 1.2e-5 kg m^2, K_a = K_b = 0.05 N m/A (5.5 A at 28 N m; 16 V back-emf at full speed),
#     R_a = 1.0 ohm, L_a = 1.0 mH, B_m = 5.0e-5 N m s/rad.
#   Motor peak torques (the drives' current limits, peak_torque / K_a: 11.4 A and 5.5 A): the URDF's
#     joint efforts over the assumed gear ratio, 150 / 101 = 1.4851 N m and 28 / 101 = 0.2772 N m.
#   Payload point 5 cm out from the flange along the tool axis (tool0 z): an assumed compact tool.
#   Gravity: [0, 0, -9.81] m/s^2 in base_link (z up).
name: ur5
description: >-
  Six-joint Universal Robots UR5 from example-robot-data's URDF; payload 0-5 kg 5 cm out from the
  flange; gear ratios and motor constants are assumed (not published).
source: >-
  URDF ur_description/urdf/ur5_robot.urdf of example-robot-data 6.0.0 (kinematics, inertials, joint
  limits, velocity limits), chain base_link -> tool0. Published by Universal Robots: payload 5 kg,
  joint speeds 180 deg/s, 48 V joint supply. Assumed (see the file header for the reasoning): gear
  ratio 101 on every joint; large-joint motors J_m = 4e-5 kg m^2, K_a = K_b = 0.13 N m/A, R_a = 0.4 ohm,
  L_a = 0.4 mH, B_m = 1e-4 N m s/rad; wrist motors J_m = 1.2e-5 kg m^2, K_a = K_b = 0.05 N m/A,
  R_a = 1 ohm, L_a = 1 mH, B_m = 5e-5 N m s/rad; the payload point 0.05 m along tool0 z.
gravity: [0.0, 0.0, -9.81]
kinematics:
  urdf: example-robot-data:ur_description/urdf/ur5_robot.urdf
  base_link: base_link
  tip_link: tool0
drives:
  shoulder_pan_joint: &large
    rotor_inertia: 4.0e-5
    viscous_friction: 1.0e-4
    torque_constant: 0.13
    back_emf_constant: 0.13
    resistance: 0.4
    inductance: 4.0e-4
    gear_ratio: 101.0
    voltage_limit: 48.0
    peak_torque: 1.4851           # N m at the motor: the URDF's 150 N m joint effort / gear ratio 101
  shoulder_lift_joint: *large
  elbow_joint: *large
  wrist_1_joint: &small
    rotor_inertia: 1.2e-5
    viscous_friction: 5.0e-5
    torque_constant: 0.05
    back_emf_constant: 0.05
    resistance: 1.0
    inductance: 1.0e-3
    gear_ratio: 101.0
    voltage_limit: 48.0
    peak_torque: 0.2772           # N m at the motor: the URDF's 28 N m joint effort / gear ratio 101
  wrist_2_joint: *small
  wrist_3_joint: *small
payload:
  mass_range: [0.0, 5.0]
  rated_mass: 5.0              # kg, the published rated payload
  com: [0.0, 0.0, 0.05]
