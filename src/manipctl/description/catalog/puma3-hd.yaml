# puma3-hd: "heavy-drive" PUMA-3, the variant of docs/methods.md §13.5 on which the thesis's
# sufficient stability conditions can hold (PUMA-3 baseline: puma3.yaml).
#
# Provenance: every number is as in puma3.yaml (Corke & Armstrong-Helouvry 1994 via Corke's
# Robotics Toolbox mdl_puma560_3.m / Puma560.py, with the same two inertia changes for the
# triangle inequality; K_a = K_b = 0.228 from Corke's RVC; R_a = 1.6 ohm and L_a = 4.8 mH
# placeholders; qd limits +-3 rad/s and the 40 V supply limit manipctl choices), EXCEPT three
# deliberate changes taken from docs/methods.md §13.5 (so this is not a real robot):
#   gear ratios x 1.5: 62.6111, 107.815, 53.7063 -> 93.91665, 161.7225, 80.55945 (docs/methods.md §13.5
#     rounds them to 93.92 / 161.72 / 80.56);
#   rotor inertia J_m = 1.8e-3 kg m^2 on every joint (a larger servo; PUMA: 2.0e-4);
#   payload range 0-2.5 kg (the PUMA's rated payload; puma3 uses the thesis's 0-20 kg), still at
#     the wrist centre (0, 0, 0.4318) m in frame 3.
# Why: the reflected motor inertia J_m / N_i^2 then dominates the link inertia M, which shrinks
# the inertial coupling and the spread of the input gains b_i over the operating region, so the
# decentralized test matrices can be positive definite (docs/methods.md §13.5 reports lambda_min(W_L) > 0).
# K_a, K_b, B_m, R_a, L_a, D-H, link inertials, limits, gravity and the ratings (motor rated_torque
# 0.9 N m, rated payload 2.5 kg: puma3.yaml's, flagged, not enforced) are unchanged.
name: puma3-hd
description: >-
  Heavy-drive PUMA-3 (docs/methods.md §13.5): puma3 links with gear ratios x1.5, J_m = 1.8e-3 kg m^2 on
  every joint and payload 0-2.5 kg, so that the decentralized sufficient conditions can hold.
source: >-
  puma3.yaml (Corke & Armstrong-Helouvry 1994 via Corke's Robotics Toolbox mdl_puma560_3.m /
  Puma560.py; link-1 inertia (0, 0.35, 0) -> (0.175, 0.35, 0.175) and link-3 I_zz 0.0125 ->
  0.020 for the triangle inequality; K_a = K_b = 0.228 from Corke's RVC; R_a = 1.6 ohm, L_a =
  4.8 mH placeholders; qd limits +-3 rad/s and 40 V supply manipctl choices) with the changes of
  docs/methods.md §13.5: gear ratios x1.5 (93.91665, 161.7225, 80.55945), J_m = 1.8e-3 kg m^2 on
  every joint, payload 0-2.5 kg (PUMA rated payload), so that J_m/N^2 dominates M and the
  thesis's sufficient condition can hold. Not a real robot.
gravity: [0.0, 0.0, -9.81]
joints:
  - name: waist
    type: revolute
    dh: {a: 0.0, alpha: 1.5707963267948966, d: 0.0, offset: 0.0}
    limits:
      q: [-2.792526803190927, 2.792526803190927]      # -160 .. 160 deg
      qd: [-3.0, 3.0]
    link:
      mass: 0.0
      com: [0.0, 0.0, 0.0]
      inertia: {xx: 0.175, yy: 0.35, zz: 0.175, xy: 0.0, yz: 0.0, xz: 0.0}  # toolbox (0, 0.35, 0)
    motor:
      rotor_inertia: 1.8e-3         # puma3: 2.0e-4
      viscous_friction: 1.48e-3
      torque_constant: 0.228
      back_emf_constant: 0.228
      resistance: 1.6
      inductance: 4.8e-3
      gear_ratio: 93.91665          # 62.6111 x 1.5
      voltage_limit: 40.0
      rated_torque: 0.9             # N m at the motor (Corke's RVC tau_max), judged against, not enforced
  - name: shoulder
    type: revolute
    dh: {a: 0.4318, alpha: 0.0, d: 0.0, offset: 0.0}
    limits:
      q: [-0.7853981633974483, 3.9269908169872414]    # -45 .. 225 deg
      qd: [-3.0, 3.0]
    link:
      mass: 17.4
      com: [-0.3638, 0.006, 0.2275]
      inertia: {xx: 0.13, yy: 0.524, zz: 0.539, xy: 0.0, yz: 0.0, xz: 0.0}
    motor:
      rotor_inertia: 1.8e-3         # puma3: 2.0e-4
      viscous_friction: 0.817e-3
      torque_constant: 0.228
      back_emf_constant: 0.228
      resistance: 1.6
      inductance: 4.8e-3
      gear_ratio: 161.7225          # 107.815 x 1.5
      voltage_limit: 40.0
      rated_torque: 0.9             # N m at the motor (Corke's RVC tau_max), judged against, not enforced
  - name: elbow
    type: revolute
    dh: {a: 0.0203, alpha: -1.5707963267948966, d: 0.15005, offset: 0.0}
    limits:
      q: [-3.9269908169872414, 0.7853981633974483]    # -225 .. 45 deg
      qd: [-3.0, 3.0]
    link:
      mass: 4.8
      com: [-0.0203, -0.0141, 0.070]
      inertia: {xx: 0.066, yy: 0.086, zz: 0.020, xy: 0.0, yz: 0.0, xz: 0.0}  # toolbox zz 0.0125
    motor:
      rotor_inertia: 1.8e-3         # puma3: 2.0e-4
      viscous_friction: 1.38e-3
      torque_constant: 0.228
      back_emf_constant: 0.228
      resistance: 1.6
      inductance: 4.8e-3
      gear_ratio: 80.55945          # 53.7063 x 1.5
      voltage_limit: 40.0
      rated_torque: 0.9             # N m at the motor (Corke's RVC tau_max), judged against, not enforced
payload:
  mass_range: [0.0, 2.5]        # puma3: [0, 20]
  rated_mass: 2.5              # kg, the PUMA 560's rated payload
  com: [0.0, 0.0, 0.4318]
