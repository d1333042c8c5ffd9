# panda: the seven-joint Franka Emika Panda from its URDF, with DC motor drives.
#
# Provenance of every number (SI units):
#   Kinematics, link masses, COMs and inertias, joint-angle limits and joint-velocity limits
#     (2.175 rad/s joints 1-4, 2.61 rad/s joints 5-7): panda_description/urdf/panda.urdf of the
#     example-robot-data package (6.0.0; generated from franka_ros's panda.urdf.xacro), read as it is;
#     the chain panda_link0 -> panda_hand_tcp. The hand is fixed to link 8 and merged into link 7; the
#     two prismatic finger joints are off the chain and locked closed (their links merged too). The
#     URDF has no transmissions.
#   Published (Franka Emika's robot and interface specifications): payload 3 kg; the joint position and
#     velocity limits above (equal to the URDF's); rated joint torques 87 N m (joints 1-4) and 12 N m
#     (joints 5-7).
#   ASSUMED, not published by Franka Emika, each chosen to be consistent with the published ratings:
#     gear ratio 100 on every joint; 48 V joint supply; motors of joints 1-4: J_m = 4.0e-5 kg m^2,
#     K_a = K_b = 0.15 N m/A (87 N m / 100 / 0.15 = 5.8 A; back-emf at 2.175 rad/s x 100 = 33 V < 48 V),
#     R_a = 1.0 ohm (5.8 A x 1 ohm + 33 V < 48 V), L_a = 1.0 mH, B_m = 1.0e-4 N m s/rad; motors of
#     joints 5-7: J_m = 1.0e-5 kg m^2, K_a = K_b = 0.04 N m/A (3 A at 12 N m; 10 V back-emf at full
#     speed), R_a = 2.0 ohm, L_a = 1.0 mH, B_m = 5.0e-5 N m s/rad.
#   Motor peak torques (the drives' current limits, peak_torque / K_a: 5.8 A and 3 A): the published
#     joint torques over the assumed gear ratio, 87 / 100 = 0.87 N m and 12 / 100 = 0.12 N m.
#   Payload point at the hand's TCP (panda_hand_tcp origin, between the fingertips): the point the
#     published payload refers to for a grasped object, assumed.
#   Gravity: [0, 0, -9.81] m/s^2 in panda_link0 (z up).
name: panda
description: >-
  Seven-joint Franka Emika Panda (with its hand) from example-robot-data's URDF; payload 0-3 kg at the
  hand's TCP; gear ratios, supply and motor constants are assumed (not published).
source: >-
  URDF panda_description/urdf/panda.urdf of example-robot-data 6.0.0 (kinematics, inertials, joint and
  velocity limits), chain panda_link0 -> panda_hand_tcp, hand merged into link 7, fingers locked closed.
  Published by Franka Emika: payload 3 kg, joint limits, rated torques 87 / 12 N m. Assumed (see the file
  header for the reasoning): gear ratio 100 on every joint, 48 V supply; joint 1-4 motors J_m = 4e-5
  kg m^2, K_a = K_b = 0.15 N m/A, R_a = 1 ohm, L_a = 1 mH, B_m = 1e-4 N m s/rad; joint 5-7 motors
  J_m = 1e-5 kg m^2, K_a = K_b = 0.04 N m/A, R_a = 2 ohm, L_a = 1 mH, B_m = 5e-5 N m s/rad; the payload
  point at the TCP.
gravity: [0.0, 0.0, -9.81]
kinematics:
  urdf: example-robot-data:panda_description/urdf/panda.urdf
  base_link: panda_link0
  tip_link: panda_hand_tcp
drives:
  panda_joint1: &large
    rotor_inertia: 4.0e-5
    viscous_friction: 1.0e-4
    torque_constant: 0.15
    back_emf_constant: 0.15
    resistance: 1.0
    inductance: 1.0e-3
    gear_ratio: 100.0
    voltage_limit: 48.0
    peak_torque: 0.87             # N m at the motor: the published 87 N m joint torque / gear ratio 100
  panda_joint2: *large
  panda_joint3: *large
  panda_joint4: *large
  panda_joint5: &small
    rotor_inertia: 1.0e-5
    viscous_friction: 5.0e-5
    torque_constant: 0.04
    back_emf_constant: 0.04
    resistance: 2.0
    inductance: 1.0e-3
    gear_ratio: 100.0
    voltage_limit: 48.0
    peak_torque: 0.12             # N m at the motor: the published 12 N m joint torque / gear ratio 100
  panda_joint6: *small
  panda_joint7: *small
payload:
  mass_range: [0.0, 3.0]
  rated_mass: 3.0              # kg, the published rated payload
  com: [0.0, 0.0, 0.0]
