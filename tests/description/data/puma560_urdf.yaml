# The catalog puma560 in URDF form: puma560.urdf was written from the catalog's standard D-H table
# (tests/dynamics/urdf_factories.py, dh_robot_to_urdf); drives and payload as the catalog's.
name: puma560-urdf
description: PUMA 560 from a URDF written from its D-H table
source: the catalog puma560 (see its provenance)
gravity: [0.0, 0.0, -9.81]
kinematics: {urdf: puma560.urdf, base_link: link0, tip_link: flange}
drives:
  waist: {rotor_inertia: 0.0002, viscous_friction: 0.00148, torque_constant: 0.228, back_emf_constant: 0.228, resistance: 1.6, inductance: 0.0048, gear_ratio: 62.6111, voltage_limit: 40.0, rated_torque: 0.9}
  shoulder: {rotor_inertia: 0.0002, viscous_friction: 0.000817, torque_constant: 0.228, back_emf_constant: 0.228, resistance: 1.6, inductance: 0.0048, gear_ratio: 107.815, voltage_limit: 40.0, rated_torque: 0.9}
  elbow: {rotor_inertia: 0.0002, viscous_friction: 0.00138, torque_constant: 0.228, back_emf_constant: 0.228, resistance: 1.6, inductance: 0.0048, gear_ratio: 53.7063, voltage_limit: 40.0, rated_torque: 0.9}
  wrist_roll: {rotor_inertia: 3.3e-05, viscous_friction: 7.12e-05, torque_constant: 0.07, back_emf_constant: 0.07, resistance: 3.0, inductance: 0.003, gear_ratio: 76.0364, voltage_limit: 40.0}
  wrist_bend: {rotor_inertia: 3.3e-05, viscous_friction: 8.26e-05, torque_constant: 0.07, back_emf_constant: 0.07, resistance: 3.0, inductance: 0.003, gear_ratio: 71.923, voltage_limit: 40.0}
  flange_roll: {rotor_inertia: 3.3e-05, viscous_friction: 3.67e-05, torque_constant: 0.07, back_emf_constant: 0.07, resistance: 3.0, inductance: 0.003, gear_ratio: 76.686, voltage_limit: 40.0}
payload:
  mass_range: [0.0, 20.0]
  rated_mass: 2.5
  com: [0.0, 0.0, 0.0]
