# Case study 8 of docs/methods.md §9.2: the global law under payload change.
id: 8
name: global_load
title: Global decentralized controller under payload change
thesis: {section: "5.4.2", figures: "5.8-5.15"}
summary: >
  As study 4 for the global law (thesis Ch. 5): designed once for 0-20 kg, tested at 0, 2.5, 10 and 20 kg, with and
  without the feed-forward, against the linear baseline and the literal thesis configuration.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {loads: [0, 20], step: 2.0e-4, horizon: 2.5}
cases:
  global: {controller: global, preset: documented, label: global, loads: [0, 2.5, 10, 20]}
  global_ff: {controller: global, preset: documented, options: {feedforward: true}, label: global + feed-forward,
              loads: [0, 2.5, 10, 20]}
  linear: {controller: linear, label: linear baseline, loads: [0, 2.5, 10, 20]}
  linear_ff: {controller: linear, options: {feedforward: true}, label: linear + feed-forward, loads: [0, 2.5, 10, 20]}
  matched: {controller: matched-linear, preset: documented, label: "matched-gain linear (K_i + g_i S_i)", loads: [0, 2.5, 10, 20]}
  matched_ff: {controller: matched-linear, preset: documented, options: {feedforward: true},
               label: "matched-gain linear (K_i + g_i S_i) + feed-forward", loads: [0, 2.5, 10, 20]}
  literal: {controller: global, preset: literal, label: "global, literal thesis options", loads: [0, 2.5, 10, 20]}
figures:
  - {file: fig5_08_global_error_joint1_loads, thesis: "5.8", kind: timeseries, variable: e_q, select: {case: global},
     joints: [waist]}
  - {file: fig5_09_global_error_joint2_loads, thesis: "5.9", kind: timeseries, variable: e_q, select: {case: global},
     joints: [shoulder]}
  - {file: fig5_10_global_error_joint3_loads, thesis: "5.10", kind: timeseries, variable: e_q, select: {case: global},
     joints: [elbow]}
  - {file: fig5_11_global_velocity_error_loads, thesis: "5.11", kind: timeseries, variable: e_qd, select: {case: global}}
  - {file: fig5_12_global_acceleration_error_loads, thesis: "5.12", kind: timeseries, variable: e_qdd,
     select: {case: global}}
  - {file: fig5_13_global_input_0kg, thesis: "5.13", kind: timeseries, variable: u, select: {case: global, payload: 0}}
  - {file: fig5_14_global_input_20kg, thesis: "5.14", kind: timeseries, variable: u, select: {case: global, payload: 20}}
  - {file: fig5_15_global_position_response_loads, thesis: "5.15", kind: response, variable: q, select: {case: global}}
  - {file: fig5_15b_global_ff_vs_linear_error_20kg, kind: timeseries, variable: e_q,
     select: {case: [global, global_ff, linear_ff], payload: 20},
     caption: "At 20 kg: the global law with and without the feed-forward, and linear + the same feed-forward."}
  - {file: fig5_15c_literal_global_error_loads, kind: timeseries, variable: e_q, select: {case: literal},
     caption: "The literal thesis configuration of the global law (+-40 V supply)."}
claims:
  - id: 8a
    text: The global law keeps the max position error at or below 0.1 x the linear baseline's at every load, on every joint.
    source: manipctl behaviour target
    expect: holds
    rule: {type: ratio, num: {case: global}, den: {case: linear}, value: max_e_q, op: "<=", threshold: 0.1}
  - id: 8b
    text: "Robust to load: |err(20 kg) - err(0 kg)| <= 1 mrad per joint (with and without feed-forward)."
    source: manipctl behaviour target; thesis [R]
    expect: holds
    rule: {type: spread, select: {case: [global, global_ff], payload: [0, 20]}, over: payload, value: max_e_q,
           op: "<=", threshold: 1.0e-3}
  - id: 8c
    text: "No chattering: total variation of u at most 50 V/s at every load."
    source: manipctl behaviour target
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: bound, select: {case: [global, global_ff]}, value: tv_u_per_s, op: "<=", threshold: 50.0}
  - id: 8d
    text: With the feed-forward on, the global law's max error is at or below 0.1 x (linear + feed-forward)'s at every load.
    source: manipctl behaviour target
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: ratio, num: {case: global_ff}, den: {case: linear_ff}, value: max_e_q, op: "<=", threshold: 0.1}
  - id: 8e
    text: The literal thesis configuration of the global law stays bounded at every load.
    source: thesis
    expect: none
    rule: {type: status, part_of: 4e, select: {case: literal}}
  - id: 8f
    text: "Against a linear law of the same gain: at every load the global law's max position error equals the matched-gain linear law's (K_i + g_i S_i; the global law has the local law's K_i and layer gains) within 1 % on every joint, with and without the feed-forward: the robust term adds nothing measurable, and 8a's and 8d's factors are the higher gain."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, pairs: [[global, matched], [global_ff, matched_ff]], value: max_e_q, op: within, threshold: 0.01}
notes:
  - "Figure numbers inside the group follow the order of docs/methods.md §9.2's 'Plotted' column ('as row 4')."
