# Case study 3 of docs/methods.md §9.2: the local decentralized law (thesis Ch. 4) at 10 kg.
id: 3
name: local_10kg
title: Local decentralized controller at 10 kg
thesis: {section: "4.5.3", figures: "4.7-4.11"}
summary: >
  The local Corless-Leitmann law u_i = -K_i x~_i + phi_i (each joint sees only its own state), designed once
  for 0-20 kg, tracks the thesis move with a 10 kg payload. Two configurations: the one docs/methods.md §13.3 documents
  as working (affine ratio bounds, error scaling omega_c = 100 rad/s, sampling-aware boundary layer; no
  feed-forward) and the literal thesis method (separate element bounds, unscaled errors, constant thesis
  eps), whose certificate and closed loop fail on this arm (docs/methods.md §13.2). Supply +-40 V unless stated.
  Every run senses as a real drive does (an encoder of 2,000 lines x 4 on each motor, each joint's Kalman observer
  estimating qd and qdd); 3b and 3c are also decided with ideal sensing (3b-ideal, 3c-ideal), as the thesis assumed.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  local: {controller: local, preset: documented, label: local, loads: [10]}
  linear: {controller: linear, label: linear baseline, loads: [10]}
  matched: {controller: matched-linear, preset: documented, label: "matched-gain linear (K_i + g_i S_i)", loads: [10]}
  literal: {controller: local, preset: literal, label: "local, literal thesis options", loads: [10]}
  literal_free: {controller: local, preset: literal, label: "local, literal, no supply limit", loads: [10],
                 scenario: {voltage_limit: null}}
figures:
  - {file: fig4_07_local_position_response_10kg, thesis: "4.7", kind: response, variable: q, select: {case: local}}
  - {file: fig4_08_local_velocity_response_10kg, thesis: "4.8", kind: response, variable: qd, select: {case: local}}
  - {file: fig4_09_local_acceleration_response_10kg, thesis: "4.9", kind: response, variable: qdd, select: {case: local}}
  - {file: fig4_10_local_error_10kg, thesis: "4.10", kind: timeseries, variable: e_q, select: {case: local}}
  - {file: fig4_11_local_input_10kg, thesis: "4.11", kind: timeseries, variable: u, select: {case: local}}
  - {file: fig4_10b_local_vs_linear_error_10kg, kind: timeseries, variable: e_q, select: {case: [local, linear]},
     caption: "The local law against the linear baseline it builds on (same K_i): the robust term removes about 95 % of the error."}
  - {file: fig4_10c_literal_local_error_10kg, kind: timeseries, variable: e_q, select: {case: [literal, literal_free]},
     caption: "The literal thesis configuration diverges: with a +-40 V supply the saturated robust term drives the arm away within 1.5 s; without a supply limit it asks for kilovolts and the armature current passes 500 A after 2 ms."}
  - {file: fig4_11b_literal_local_input_10kg, kind: timeseries, variable: u, select: {case: literal},
     caption: "Input of the literal local law (+-40 V supply): it saturates from the first samples (robust terms of 1e2-1e5 V are asked for, docs/methods.md §13.2)."}
claims:
  - id: 3a
    text: "Close tracking: the local law (§13.3 options) keeps the max position error at or below 0.1 x the linear baseline's on every joint (10 kg)."
    source: manipctl behaviour target; thesis [S-abs]
    expect: holds
    rule: {type: ratio, num: {case: local}, den: {case: linear}, value: max_e_q, op: "<=", threshold: 0.1}
  - id: 3b
    text: "All three states are tracked closely: position, velocity and acceleration errors are each smaller than the linear baseline's."
    source: thesis [S-abs] ("close tracking of all three states")
    expect: none
    ideal: none
    rule: {type: ratio, num: {case: local}, den: {case: linear}, value: [max_e_q, max_e_qd, max_e_qdd], op: "<",
           threshold: 1.0}
  - id: 3c
    text: "Smooth inputs: no chattering, total variation of u at most 50 V/s on every joint."
    source: manipctl behaviour target; thesis [S-abs]
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: bound, select: {case: local}, value: tv_u_per_s, op: "<=", threshold: 50.0}
  - id: 3d
    text: "Bounded inputs: the voltage never reaches the +-40 V supply limit."
    source: thesis [S-abs] ("bounded, smooth inputs")
    expect: none
    rule: {type: bound, select: {case: local}, value: frac_saturated, op: "<=", threshold: 0.0}
  - id: 3e
    text: "The literal local design is certified on puma3 0-20 kg: lambda_min(W_L) > 0, the comparison matrix and the rho system pass their M-matrix tests."
    source: thesis §4.3; manipctl behaviour target and an independent prototype (docs/methods.md §13.2) expect the negative result
    expect: fails
    note: "One finding: no thesis certificate holds on puma3 0-20 kg, for any law; 9b, 10d, 12c and 13c are its sub-items (the global, Method 1 and Method 2 designs)."
    rule:
      type: certificate
      select: {case: literal}
      require:
        - {field: test_matrix_min_eig, op: ">", value: 0}
        - {field: comparison_m_matrix, op: "==", value: true}
        - {field: rho_system_ok, op: "==", value: true}
  - id: 3f
    text: The literal local law keeps the arm on the trajectory (the closed loop stays bounded) at 10 kg.
    source: thesis; an independent prototype (docs/methods.md §13.2) reports divergence
    expect: fails
    rule: {type: status, select: {case: [literal, literal_free]}}
  - id: 3g
    text: "Against a linear law of the same gain: the local law's max position error equals that of the matched-gain linear law u = uff - (K_i + g_i S_i) xt (its linearisation inside the sampling-aware boundary layer) within 1 % on every joint: at 10 kg the robust term adds nothing measurable, and 3a's factor over the linear baseline is the higher gain."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, num: {case: local}, den: {case: matched}, value: max_e_q, op: within, threshold: 0.01}
  - id: 3h
    text: The local law never leaves its boundary layer (no time outside it on any joint), so it acts as the linear law of 3g throughout the run.
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: bound, select: {case: local}, value: time_outside, op: "<=", threshold: 0.0}
notes:
  - "§13.3 options: bounds: ratio, error_scaling: 100, boundary_layer: sampled (preset 'documented'); literal:
    bounds: element, error_scaling: null, boundary_layer: constant, eps = (0.25, 0.2, 0.54) (preset 'literal')."
  - "Even with the §13.3 options the local design has no certificate on puma3 0-20 kg (lambda_min(W_L) < 0, the rho
    M-matrix test fails because the input coupling is too large); the controller works anyway (claims 3a-3d)."
