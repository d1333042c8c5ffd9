# Case study 4 of docs/methods.md §9.2: the local law under payload change.
id: 4
name: local_load
title: Local decentralized controller under payload change
thesis: {section: "4.5.3.1", figures: "4.12-4.19"}
summary: >
  The local law is designed once for 0-20 kg and tested at 0, 2.5 (the rated payload), 10 and 20 kg without being told the payload.
  Compared with the linear baseline (same K_i), with and without the decentralized nominal feed-forward
  u_ff,i = (qddd_di - abar_i . x_di) / bbar_i, and with the literal thesis configuration.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {loads: [0, 20], step: 2.0e-4, horizon: 2.5}
cases:
  local: {controller: local, preset: documented, label: local, loads: [0, 2.5, 10, 20]}
  local_ff: {controller: local, preset: documented, options: {feedforward: true}, label: local + feed-forward,
             loads: [0, 2.5, 10, 20]}
  linear: {controller: linear, label: linear baseline, loads: [0, 2.5, 10, 20]}
  linear_ff: {controller: linear, options: {feedforward: true}, label: linear + feed-forward, loads: [0, 2.5, 10, 20]}
  matched: {controller: matched-linear, preset: documented, label: "matched-gain linear (K_i + g_i S_i)", loads: [0, 2.5, 10, 20]}
  matched_ff: {controller: matched-linear, preset: documented, options: {feedforward: true},
               label: "matched-gain linear (K_i + g_i S_i) + feed-forward", loads: [0, 2.5, 10, 20]}
  literal: {controller: local, preset: literal, label: "local, literal thesis options", loads: [0, 2.5, 10, 20]}
figures:
  - {file: fig4_12_local_error_joint1_loads, thesis: "4.12", kind: timeseries, variable: e_q, select: {case: local},
     joints: [waist]}
  - {file: fig4_13_local_error_joint2_loads, thesis: "4.13", kind: timeseries, variable: e_q, select: {case: local},
     joints: [shoulder]}
  - {file: fig4_14_local_error_joint3_loads, thesis: "4.14", kind: timeseries, variable: e_q, select: {case: local},
     joints: [elbow]}
  - {file: fig4_15_local_velocity_error_loads, thesis: "4.15", kind: timeseries, variable: e_qd, select: {case: local}}
  - {file: fig4_16_local_acceleration_error_loads, thesis: "4.16", kind: timeseries, variable: e_qdd,
     select: {case: local}}
  - {file: fig4_17_local_input_0kg, thesis: "4.17", kind: timeseries, variable: u, select: {case: local, payload: 0}}
  - {file: fig4_18_local_input_20kg, thesis: "4.18", kind: timeseries, variable: u, select: {case: local, payload: 20}}
  - {file: fig4_19_local_position_response_loads, thesis: "4.19", kind: response, variable: q, select: {case: local}}
  - {file: fig4_19b_local_ff_vs_linear_error_20kg, kind: timeseries, variable: e_q,
     select: {case: [local, local_ff, linear_ff], payload: 20},
     caption: "At 20 kg: the local law with and without the feed-forward, and the linear baseline with the same feed-forward (the linear baseline alone, 12-37 mrad, is in fig4_06)."}
  - {file: fig4_19c_literal_local_error_loads, kind: timeseries, variable: e_q, select: {case: literal},
     caption: "The literal thesis configuration diverges at every load (+-40 V supply)."}
claims:
  - id: 4a
    text: The local law keeps the max position error at or below 0.1 x the linear baseline's at every load, on every joint.
    source: manipctl behaviour target; thesis [S-abs]
    expect: holds
    rule: {type: ratio, num: {case: local}, den: {case: linear}, value: max_e_q, op: "<=", threshold: 0.1}
  - id: 4b
    text: "Tracking is nearly insensitive to the load: |err(20 kg) - err(0 kg)| <= 1 mrad per joint (with and without feed-forward)."
    source: manipctl behaviour target; thesis [S-abs]
    expect: holds
    rule: {type: spread, select: {case: [local, local_ff], payload: [0, 20]}, over: payload, value: max_e_q,
           op: "<=", threshold: 1.0e-3}
  - id: 4c
    text: "No chattering: total variation of u at most 50 V/s at every load."
    source: manipctl behaviour target
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: bound, select: {case: [local, local_ff]}, value: tv_u_per_s, op: "<=", threshold: 50.0}
  - id: 4d
    text: With the feed-forward on, the local law's max error is at or below 0.1 x (linear + feed-forward)'s at every load.
    source: manipctl behaviour target
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: ratio, num: {case: local_ff}, den: {case: linear_ff}, value: max_e_q, op: "<=", threshold: 0.1}
  - id: 4e
    text: The literal thesis configuration stays bounded at every load.
    source: thesis; an independent prototype (docs/methods.md §13.2) reports divergence
    expect: fails
    note: "One finding with 8e as its sub-item: the global law in the literal configuration diverges at the same times with the same errors."
    rule: {type: status, select: {case: literal}}
  - id: 4f
    text: "Against a linear law of the same gain: at every load the local law's max position error equals the matched-gain linear law's (K_i + g_i S_i, its linearisation inside the boundary layer) within 1 % on every joint, with and without the feed-forward: the robust term adds nothing measurable, and 4a's and 4d's factors are the higher gain."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, pairs: [[local, matched], [local_ff, matched_ff]], value: max_e_q, op: within, threshold: 0.01}
  - id: 4g
    text: The local law never leaves its boundary layer at any load (no time outside it on any joint, with and without feed-forward).
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: bound, select: {case: [local, local_ff]}, value: time_outside, op: "<=", threshold: 0.0}
notes:
  - "Figure numbers inside the group follow the order of docs/methods.md §9.2's 'Plotted' column (per joint: error; velocity
    and acceleration errors; inputs at 0 and 20 kg; responses); the thesis's exact assignment is not available."
