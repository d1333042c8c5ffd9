# three faults: resistance <= 0 (joint 0), unknown key (joint 1 link), NaN gear ratio (joint 1)
name: two-faulty-joints
description: literal file with exactly three problems
source: tests/description
gravity: [0.0, 0.0, -9.81]
joints:
  - name: a
    type: revolute
    dh: {a: 0.0, alpha: 1.5707963267948966, d: 0.0, offset: 0.0}
    limits: {q: [-1.0, 1.0], qd: [-3.0, 3.0]}
    link:
      mass: 1.0
      com: [0.0, 0.0, 0.0]
      inertia: {xx: 0.1, yy: 0.1, zz: 0.1, xy: 0.0, yz: 0.0, xz: 0.0}
    motor: {rotor_inertia: 2e-4, viscous_friction: 1e-3, torque_constant: 0.2,
            back_emf_constant: 0.2, resistance: -1.6, inductance: 4.8e-3, gear_ratio: 50}
  - name: b
    type: revolute
    dh: {a: 0.4, alpha: 0.0, d: 0.0, offset: 0.0}
    limits: {q: [-1.0, 1.0], qd: [-3.0, 3.0]}
    link:
      mass: 2.0
      com: [-0.2, 0.0, 0.0]
      colour: red
      inertia: {xx: 0.01, yy: 0.05, zz: 0.05, xy: 0.0, yz: 0.0, xz: 0.0}
    motor: {rotor_inertia: 2e-4, viscous_friction: 1e-3, torque_constant: 0.2,
            back_emf_constant: 0.2, resistance: 1.6, inductance: 4.8e-3, gear_ratio: .nan}
payload: {mass_range: [0.0, 1.0], com: [0.0, 0.0, 0.0]}
