# planar2: two-link planar arm in a vertical plane, for analytic tests (not a real robot).
#
# Provenance: every number is a manipctl choice made for easy closed-form checks.
#   Links: uniform thin rods, length a = 0.5 m, mass m = 3.0 kg. Standard D-H with alpha = 0,
#     d = 0, so both joint axes are along base z and the arm moves in the base x-y plane; frame i
#     sits at the distal end of link i, hence the COM is at (-a/2, 0, 0) in frame i. Inertia
#     about the COM: m a^2 / 12 = 0.0625 kg m^2 about y and z, 0 about the rod axis x (a thin
#     rod; (0, I, I) meets the triangle inequality with equality).
#   Gravity [0, -9.81, 0] m/s^2: base y points up, so q = (0, 0) is the horizontal arm.
#   Motors: simple illustrative servos, identical on both joints: J_m = 1.0e-4 kg m^2,
#     B_m = 1.0e-4 N m s/rad, K_a = K_b = 0.1 N m/A, R_a = 1.0 ohm, L_a = 1.0 mH, gear ratio
#     50, 24 V supply limit.
#   Limits: q in [-pi, pi] rad, qd in [-3, 3] rad/s on both joints.
#   Payload: 0-2 kg point mass at the tip, the frame-2 origin (0, 0, 0).
name: planar2
description: >-
  Two-link planar arm (uniform 0.5 m, 3 kg rods) in a vertical plane with simple DC servos;
  payload 0-2 kg at the tip. For analytic tests.
source: >-
  manipctl choices for closed-form tests: uniform thin rods a = 0.5 m, m = 3.0 kg, COM (-a/2,
  0, 0) in frame i, inertia (0, m a^2/12, m a^2/12) = (0, 0.0625, 0.0625) kg m^2; gravity
  [0, -9.81, 0]; motors J_m = 1e-4 kg m^2, B_m = 1e-4 N m s/rad, K_a = K_b = 0.1, R_a = 1 ohm,
  L_a = 1 mH, gear ratio 50, 24 V; payload 0-2 kg at the tip (frame-2 origin).
gravity: [0.0, -9.81, 0.0]
joints:
  - name: shoulder
    type: revolute
    dh: {a: 0.5, alpha: 0.0, d: 0.0, offset: 0.0}
    limits:
      q: [-3.141592653589793, 3.141592653589793]
      qd: [-3.0, 3.0]
    link:
      mass: 3.0
      com: [-0.25, 0.0, 0.0]
      inertia: {xx: 0.0, yy: 0.0625, zz: 0.0625, xy: 0.0, yz: 0.0, xz: 0.0}
    motor:
      rotor_inertia: 1.0e-4
      viscous_friction: 1.0e-4
      torque_constant: 0.1
      back_emf_constant: 0.1
      resistance: 1.0
      inductance: 1.0e-3
      gear_ratio: 50.0
      voltage_limit: 24.0
  - name: elbow
    type: revolute
    dh: {a: 0.5, alpha: 0.0, d: 0.0, offset: 0.0}
    limits:
      q: [-3.141592653589793, 3.141592653589793]
      qd: [-3.0, 3.0]
    link:
      mass: 3.0
      com: [-0.25, 0.0, 0.0]
      inertia: {xx: 0.0, yy: 0.0625, zz: 0.0625, xy: 0.0, yz: 0.0, xz: 0.0}
    motor:
      rotor_inertia: 1.0e-4
      viscous_friction: 1.0e-4
      torque_constant: 0.1
      back_emf_constant: 0.1
      resistance: 1.0
      inductance: 1.0e-3
      gear_ratio: 50.0
      voltage_limit: 24.0
payload:
  mass_range: [0.0, 2.0]
  com: [0.0, 0.0, 0.0]
