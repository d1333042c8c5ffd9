# puma560: the six-joint Unimation PUMA 560 with DC motor drives.
#
# Provenance of every number (SI units, standard D-H):
#   Joints 1-3: exactly as puma3.yaml (see its header): Corke & Armstrong-Helouvry (1994) via
#     Corke's Robotics Toolbox (mdl_puma560_3.m, roboticstoolbox/models/DH/Puma560.py), with the
#     same two inertia changes required by the rigid-body triangle inequality:
#       link 1 (0, 0.35, 0) -> (0.175, 0.35, 0.175): dynamics unchanged (link 1 only turns
#         about its own y_1 = z_0 axis, through its COM, so only I_yy1 enters);
#       link 3 I_zz 0.0125 -> 0.020 (= I_yy3 - I_xx3): adds at most 0.0075 kg m^2 to M_11.
#     Motors 1-3 as puma3 (K_a = K_b = 0.228 from Corke's RVC; R_a = 1.6 ohm, L_a = 4.8 mH
#     placeholders of docs/methods.md §10.2).
#   Joints 4-6 (wrist): Puma560.py of petercorke/robotics-toolbox-python: D-H rows, masses,
#     COMs, inertias (all satisfy the triangle inequality as given), J_m = 33e-6 kg m^2,
#     gear-ratio magnitudes 76.0364, 71.923, 76.686 (toolbox signs are all positive here),
#     B_m = 71.2e-6, 82.6e-6, 36.7e-6 N m s/rad, joint limits -110..170, -100..100, -266..266
#     deg (Wang & Chen 1991), converted to rad.
#   PLACEHOLDERS, not in the toolbox and not verified: wrist-motor K_a = K_b = 0.07 N m/A,
#     R_a = 3.0 ohm, L_a = 3.0 mH (plausible for a small servo with J_m = 33e-6 kg m^2;
#     1 ms electrical time constant).
#   Base height: Puma560.py sets d_1 = 0.672 m (mounting surface to shoulder axis); it is a
#     constant translation along the gravity axis with no effect on M, Coriolis or gravity
#     torques, and is set to 0 here so that joints 1-3 are identical to puma3.
#   Joint-velocity limits +-3 rad/s on every joint and the 40 V supply limit: manipctl choices.
#   Payload: 0-20 kg (the thesis's load range) point mass at the frame-6 origin, (0, 0, 0) m in
#     frame 6. With d_5 = d_6 = 0 that point is the wrist centre, the same physical point as
#     puma3's payload (0, 0, 0.4318) in frame 3. No tool offset is modelled.
#   Ratings (reported and flagged, never enforced: the thesis's case studies assume an unlimited drive):
#     motor rated_torque 0.9 N m at the motor shaft on joints 1-3: tau_max of the PUMA joint-2 motor in Corke's
#     "Robotics, Vision and Control" independent-joint example (the source of K_a), assumed for joints 1
#     and 3 too; rated payload 2.5 kg, the PUMA 560's published rating (commonly cited; not checked here
#     against a Unimation datasheet). Heavier payloads, e.g. the thesis's 10 and 20 kg, are beyond it.
#   Gravity: [0, 0, -9.81] m/s^2, base z up.
name: puma560
description: >-
  Six-joint PUMA 560 (Corke & Armstrong-Helouvry 1994) with DC motors; wrist-motor electrical
  constants are placeholders; payload 0-20 kg at the wrist centre (frame-6 origin).
source: >-
  Corke & Armstrong-Helouvry (1994) PUMA 560 consensus parameters as coded in Corke's Robotics
  Toolbox (mdl_puma560_3.m, Puma560.py): D-H (d_1 = 0.672 m base height dropped), masses, COMs,
  inertias, J_m, |gear ratio|, B_m, joint-angle limits (Wang & Chen 1991). Changed for the
  rigid-body triangle inequality: link-1 inertia (0, 0.35, 0) -> (0.175, 0.35, 0.175) (dynamics
  unchanged) and link-3 I_zz 0.0125 -> 0.020 (adds at most 0.0075 kg m^2 to M_11). Motors 1-3:
  K_a = K_b = 0.228 (Corke's RVC), R_a = 1.6 ohm, L_a = 4.8 mH placeholders (docs/methods.md
  §10.2). Motors 4-6: K_a = K_b = 0.07, R_a = 3.0 ohm, L_a = 3.0 mH placeholders. qd limits
  +-3 rad/s and the 40 V supply are manipctl choices. Payload 0-20 kg at the frame-6 origin
  (the wrist centre). Ratings, flagged and not enforced: motors 1-3 rated torque 0.9 N m (Corke's
  RVC tau_max), wrist motors unrated, rated payload 2.5 kg.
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
      rotor_inertia: 2.0e-4
      viscous_friction: 1.48e-3
      torque_constant: 0.228
      back_emf_constant: 0.228
      resistance: 1.6
      inductance: 4.8e-3
      gear_ratio: 62.6111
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
      rotor_inertia: 2.0e-4
      viscous_friction: 0.817e-3
      torque_constant: 0.228
      back_emf_constant: 0.228
      resistance: 1.6
      inductance: 4.8e-3
      gear_ratio: 107.815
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
      rotor_inertia: 2.0e-4
      viscous_friction: 1.38e-3
      torque_constant: 0.228
      back_emf_constant: 0.228
      resistance: 1.6
      inductance: 4.8e-3
      gear_ratio: 53.7063
      voltage_limit: 40.0
      rated_torque: 0.9             # N m at the motor (Corke's RVC tau_max), judged against, not enforced
  - name: wrist_roll
    type: revolute
    dh: {a: 0.0, alpha: 1.5707963267948966, d: 0.4318, offset: 0.0}
    limits:
      q: [-1.9198621771937625, 2.9670597283903604]    # -110 .. 170 deg
      qd: [-3.0, 3.0]
    link:
      mass: 0.82
      com: [0.0, 0.019, 0.0]
      inertia: {xx: 1.8e-3, yy: 1.3e-3, zz: 1.8e-3, xy: 0.0, yz: 0.0, xz: 0.0}
    motor:
      rotor_inertia: 33.0e-6
      viscous_friction: 71.2e-6
      torque_constant: 0.07              # placeholder
      back_emf_constant: 0.07            # placeholder
      resistance: 3.0                    # placeholder
      inductance: 3.0e-3                 # placeholder
      gear_ratio: 76.0364
      voltage_limit: 40.0
  - name: wrist_bend
    type: revolute
    dh: {a: 0.0, alpha: -1.5707963267948966, d: 0.0, offset: 0.0}
    limits:
      q: [-1.7453292519943295, 1.7453292519943295]    # -100 .. 100 deg
      qd: [-3.0, 3.0]
    link:
      mass: 0.34
      com: [0.0, 0.0, 0.0]
      inertia: {xx: 0.3e-3, yy: 0.4e-3, zz: 0.3e-3, xy: 0.0, yz: 0.0, xz: 0.0}
    motor:
      rotor_inertia: 33.0e-6
      viscous_friction: 82.6e-6
      torque_constant: 0.07              # placeholder
      back_emf_constant: 0.07            # placeholder
      resistance: 3.0                    # placeholder
      inductance: 3.0e-3                 # placeholder
      gear_ratio: 71.923
      voltage_limit: 40.0
  - name: flange_roll
    type: revolute
    dh: {a: 0.0, alpha: 0.0, d: 0.0, offset: 0.0}
    limits:
      q: [-4.642575810304916, 4.642575810304916]      # -266 .. 266 deg
      qd: [-3.0, 3.0]
    link:
      mass: 0.09
      com: [0.0, 0.0, 0.032]
      inertia: {xx: 0.15e-3, yy: 0.15e-3, zz: 0.04e-3, xy: 0.0, yz: 0.0, xz: 0.0}
    motor:
      rotor_inertia: 33.0e-6
      viscous_friction: 36.7e-6
      torque_constant: 0.07              # placeholder
      back_emf_constant: 0.07            # placeholder
      resistance: 3.0                    # placeholder
      inductance: 3.0e-3                 # placeholder
      gear_ratio: 76.686
      voltage_limit: 40.0
payload:
  mass_range: [0.0, 20.0]
  rated_mass: 2.5              # kg, the PUMA 560's rated payload
  com: [0.0, 0.0, 0.0]
