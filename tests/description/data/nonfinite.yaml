# YAML non-finite literals: .nan, .inf and -.inf must all be rejected
name: nonfinite
description: literal file with YAML non-finite numbers
source: tests/description
gravity: [0.0, 0.0, .nan]
joints:
  - name: a
    type: revolute
    dh: {a: .inf, alpha: 0.0, d: 0.0, offset: -.inf}
    limits: {q: [-1.0, 1.0], qd: [-3.0, 3.0]}
    link:
      mass: 1.0
      com: [0.0, 0.0, 0.0]
      inertia: {xx: 0.1, yy: 0.1, zz: 0.1, xy: 0.0, yz: 0.0, xz: 0.0}
    motor: {rotor_inertia: 2.0e-4, viscous_friction: 1.0e-3, torque_constant: 0.2,
            back_emf_constant: 0.2, resistance: 1.6, inductance: 4.8e-3, gear_ratio: 50.0,
            voltage_limit: .inf}
payload: {mass_range: [0.0, 1.0], com: [0.0, 0.0, 0.0]}
