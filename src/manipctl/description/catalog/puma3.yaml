# puma3: first three links of the Unimation PUMA 560 with DC motor drives (docs/methods.md §10).
#
# Provenance of every number (SI units, standard D-H; docs/methods.md §10):
#   D-H rows, link masses, COMs, inertias, rotor inertias J_m, gear ratios and viscous friction B_m:
#     Corke & Armstrong-Helouvry (1994), "A search for consensus among model parameters reported
#     for the PUMA 560 robot", ICRA, pp. 1608-1613, as coded in Corke's Robotics Toolbox:
#     petercorke/robotics-toolbox-matlab mdl_puma560_3.m ("Puma 560 3 axis, params of 8/95") and
#     petercorke/robotics-toolbox-python roboticstoolbox/models/DH/Puma560.py (identical link data).
#     m_1 = 0 as in the toolbox (m_1 does not enter the dynamics: link 1 turns about its own
#     COM axis). Products of inertia are 0. Gear ratios are the toolbox's magnitudes
#     (toolbox signs -62.6111, 107.815, -53.7063) so that positive voltage moves the joint
#     positively.
#   Two inertias CHANGED from the toolbox, because the toolbox's principal moments violate the
#   rigid-body triangle inequality I1 + I2 >= I3 that the schema enforces:
#     link 1: toolbox (0, 0.35, 0) -> (0.175, 0.35, 0.175). Link 1 rotates only about z_0, which
#       is its own y_1 axis (alpha_1 = +pi/2), and its COM lies on that axis, so only I_yy1
#       enters the dynamics: M, Coriolis and gravity are unchanged (checked numerically in
#       tests/description). I_xx1 = I_zz1 = I_yy1 / 2 = 0.175 is the smallest equal pair that
#       satisfies the inequality.
#     link 3: toolbox I_zz3 = 0.0125 -> 0.020 (= I_yy3 - I_xx3), the minimal change to the
#       smallest, least well-determined moment. I_yy3 = 0.086, the moment about joint 3's own
#       axis, is kept. This does change the dynamics: M_11 grows by 0.0075 (z_3 . z_0)^2 kg m^2
#       (at most 0.0075, about 0.26 % of M_11 ~ 2.9 kg m^2); no other entry changes.
#   Joint-angle limits: Puma560.py (Wang & Chen 1991), -160..160, -45..225, -225..45 deg,
#     converted to rad.
#   Joint-velocity limits: +-3 rad/s, a manipctl choice (docs/methods.md §8 gives the PUMA's joint speeds as
#     about 1.5-3 rad/s and the §8 move peaks at 1 rad/s). Not from a primary source.
#   Motors: K_a = K_b = 0.228 N m/A, the PUMA joint-2 motor constant of Corke's "Robotics, Vision
#     and Control" independent-joint example, used for all three joints (an assumption,
#     docs/methods.md §10.2). R_a = 1.6 ohm and L_a = 4.8 mH are PLACEHOLDERS (docs/methods.md §10.2; plausible for a
#     0.2 N m/A servo, 3 ms electrical time constant), not verified against a primary source.
#     voltage_limit 40 V: the optional +-40 V supply of docs/methods.md §10.2 (off by default in the thesis).
#   Payload: 0-20 kg point mass at the wrist centre, (0, 0, 0.4318) m in frame 3 (d_4 of the
#     PUMA), the thesis's load range (docs/methods.md §10.1). The wrist links 4-6 are omitted, as in the
#     toolbox's 3-axis model.
#   Ratings (reported and flagged, never enforced: the thesis's case studies assume an unlimited drive):
#     motor rated_torque 0.9 N m at the motor shaft on joints 1-3: tau_max of the PUMA joint-2 motor in Corke's
#     "Robotics, Vision and Control" independent-joint example (the source of K_a), assumed for joints 1
#     and 3 too; rated payload 2.5 kg, the PUMA 560's published rating (commonly cited; not checked here
#     against a Unimation datasheet). Heavier payloads, e.g. the thesis's 10 and 20 kg, are beyond it.
#   Gravity: [0, 0, -9.81] m/s^2, base z up.
name: puma3
description: >-
  First three links of the PUMA 560 (Corke & Armstrong-Helouvry 1994) with armature-controlled
  DC motors; payload 0-20 kg at the wrist centre.
source: >-
  Corke & Armstrong-Helouvry (1994) PUMA 560 consensus parameters as coded in Corke's Robotics
  Toolbox (mdl_puma560_3.m, Puma560.py): D-H, masses, COMs, inertias, J_m, |gear ratio|, B_m,
  joint-angle limits (Wang & Chen 1991). Changed from the toolbox to satisfy the rigid-body
  triangle inequality: link-1 inertia (0, 0.35, 0) -> (0.175, 0.35, 0.175) (dynamics
  unchanged, only I_yy1 enters) and link-3 I_zz 0.0125 -> 0.020 (= I_yy - I_xx; adds at most
  0.0075 kg m^2 to M_11). K_a = K_b = 0.228 from Corke's Robotics, Vision and Control (joint 2,
  assumed for all). R_a = 1.6 ohm, L_a = 4.8 mH are placeholders (docs/methods.md §10.2).
  qd limits +-3 rad/s and the 40 V supply limit are manipctl choices. Payload 0-20 kg at the
  wrist centre (0, 0, 0.4318) m in frame 3 (thesis load range). Ratings, flagged and not enforced:
  motor rated torque 0.9 N m (tau_max of Corke's RVC, assumed for all three), rated payload 2.5 kg.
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
payload:
  mass_range: [0.0, 20.0]
  rated_mass: 2.5              # kg, the PUMA 560's rated payload
  com: [0.0, 0.0, 0.4318]
