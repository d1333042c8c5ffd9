# Case study 14 of docs/methods.md §9.2: both hierarchical methods under payload change.
id: 14
name: hier_load
title: Hierarchical methods 1 and 2 under payload change
thesis: {section: "6.5.3", figures: "6.15-6.24"}
summary: >
  Methods 1 and 2 (§13.3 options, feed-forward, T_c = 0.01 s) designed once for 0-20 kg and tested at 0, 2.5
  (the rated payload), 10 and 20 kg, against the linear baseline.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {loads: [0, 20], step: 2.0e-4, horizon: 2.5}
cases:
  hier1: {controller: hier1, preset: documented, options: {feedforward: true, coordinator_period_s: 0.01},
          label: "hierarchical M1 + ff", loads: [0, 2.5, 10, 20]}
  hier2: {controller: hier2, preset: documented, options: {feedforward: true, coordinator_period_s: 0.01},
          label: "hierarchical M2 + ff", loads: [0, 2.5, 10, 20]}
  linear: {controller: linear, label: linear baseline, loads: [0, 2.5, 10, 20]}
  linear_ff: {controller: linear, options: {feedforward: true}, label: linear + ff, loads: [0, 2.5, 10, 20]}
  matched: {controller: matched-linear, preset: documented, options: {feedforward: true},
            label: "matched-gain linear (K_i + g_i S_i) + ff", loads: [0, 2.5, 10, 20]}
figures:
  - {file: fig6_15_hier1_error_joint1_loads, thesis: "6.15", kind: timeseries, variable: e_q, select: {case: hier1},
     joints: [waist]}
  - {file: fig6_16_hier1_error_joint2_loads, thesis: "6.16", kind: timeseries, variable: e_q, select: {case: hier1},
     joints: [shoulder]}
  - {file: fig6_17_hier1_error_joint3_loads, thesis: "6.17", kind: timeseries, variable: e_q, select: {case: hier1},
     joints: [elbow]}
  - {file: fig6_18_hier2_error_joint1_loads, thesis: "6.18", kind: timeseries, variable: e_q, select: {case: hier2},
     joints: [waist]}
  - {file: fig6_19_hier2_error_joint2_loads, thesis: "6.19", kind: timeseries, variable: e_q, select: {case: hier2},
     joints: [shoulder]}
  - {file: fig6_20_hier2_error_joint3_loads, thesis: "6.20", kind: timeseries, variable: e_q, select: {case: hier2},
     joints: [elbow]}
  - {file: fig6_21_hier1_input_0kg, thesis: "6.21", kind: timeseries, variable: u, select: {case: hier1, payload: 0}}
  - {file: fig6_22_hier1_input_20kg, thesis: "6.22", kind: timeseries, variable: u, select: {case: hier1, payload: 20}}
  - {file: fig6_23_hier2_input_0kg, thesis: "6.23", kind: timeseries, variable: u, select: {case: hier2, payload: 0}}
  - {file: fig6_24_hier2_input_20kg, thesis: "6.24", kind: timeseries, variable: u, select: {case: hier2, payload: 20}}
claims:
  - id: 14a
    text: "Method 1 is robust to load: |err(20 kg) - err(0 kg)| <= 1 mrad per joint (the bar the local and global laws meet)."
    source: thesis [S-abs]; threshold as in the manipctl behaviour targets of the local and global laws
    expect: none
    rule: {type: spread, select: {case: hier1, payload: [0, 20]}, over: payload, value: max_e_q, op: "<=",
           threshold: 1.0e-3}
  - id: 14b
    text: "Method 2 is robust to load: |err(20 kg) - err(0 kg)| <= 1 mrad per joint."
    source: thesis [S-abs]; threshold as in the manipctl behaviour targets of the local and global laws
    expect: none
    rule: {type: spread, select: {case: hier2, payload: [0, 20]}, over: payload, value: max_e_q, op: "<=",
           threshold: 1.0e-3}
  - id: 14c
    text: Both methods keep the max error at or below half the linear baseline's at every load, on every joint.
    source: thesis [S-abs]; threshold [C]
    expect: none
    rule: {type: ratio, num: {case: [hier1, hier2]}, den: {case: linear}, value: max_e_q, op: "<=", threshold: 0.5}
  - id: 14d
    text: "No chattering: total variation of u at most 50 V/s at every load."
    source: manipctl behaviour target (threshold)
    expect: none
    ideal: none
    rule: {type: bound, select: {case: [hier1, hier2]}, value: tv_u_per_s, op: "<=", threshold: 50.0}
  - id: 14e
    text: "14c judged against the linear law with the same feed-forward (linear + ff): both methods keep the max error at or below half of it at every load, on every joint. Measured (full mode): with the encoder Method 1 0.33-0.68, Method 2 0.043-0.14; with ideal sensing Method 1 0.32-0.39, Method 2 0.042-0.055."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: ratio, num: {case: [hier1, hier2]}, den: {case: linear_ff}, match: [payload], value: max_e_q, op: "<=",
           threshold: 0.5}
  - id: 14f
    text: "Judged against a linear law of the same gain: at every load Method 2 is within 10 % of the matched-gain linear law (K_i + g_i S_i, + the same ff) on every joint. Measured (full mode): 0.93-1.35 with the encoder, 0.913-0.975 with ideal sensing."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: ratio, num: {case: hier2}, den: {case: matched}, match: [payload], value: max_e_q, op: within,
           threshold: 0.1}
  - id: 14g
    text: "Judged against a linear law of the same gain: at every load the matched-gain linear law tracks better than Method 1 on every joint (Method 1's robust term is held for T_c = 0.01 s). Measured (full mode): Method 1's error is 4.5-7.3 x the matched law's with the encoder (6.5-7.3 with ideal sensing)."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, num: {case: hier1}, den: {case: matched}, match: [payload], value: max_e_q, op: ">",
           threshold: 1.0}
notes:
  - "Figure numbers inside the group follow docs/methods.md §9.2 ('responses and errors per joint; inputs at 0 and 20 kg')."
