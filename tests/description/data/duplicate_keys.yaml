name: dup
description: a key given twice in one mapping
source: tests/description
gravity: [0.0, 0.0, -9.81]
joints:
  - name: a
    type: revolute
    dh: {a: 0.0, alpha: 0.0, d: 0.0, offset: 0.0}
    limits: {q: [-1.0, 1.0], qd: [-3.0, 3.0]}
    link:
      mass: 1.0
      mass: 2.0
      com: [0.0, 0.0, 0.0]
      inertia: {xx: 0.1, yy: 0.1, zz: 0.1, xy: 0.0, yz: 0.0, xz: 0.0}
    motor: {rotor_inertia: 2.0e-4, viscous_friction: 1.0e-3, torque_constant: 0.2,
            back_emf_constant: 0.2, resistance: 1.6, inductance: 4.8e-3, gear_ratio: 50.0}
payload: {mass_range: [0.0, 1.0], com: [0.0, 0.0, 0.0]}
