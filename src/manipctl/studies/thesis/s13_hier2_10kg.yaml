# Case study 13 of docs/methods.md §9.2: hierarchical control, method 2 (Ch. 6), at 10 kg.
id: 13
name: hier2_10kg
title: Hierarchical control, method 2, at 10 kg
thesis: {section: "6.5.2", figures: "6.10-6.14"}
summary: >
  Method 2 (docs/methods.md §7.2): robust local controllers for the decoupled subsystems (local uncertainty only) at the
  control rate, and a coordinator that every T_c = 0.01 s compensates the interconnections from the states and the
  last controls of all joints. §13.3 options with the feed-forward, 10 kg.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  hier2: {controller: hier2, preset: documented, options: {feedforward: true, coordinator_period_s: 0.01},
          label: "hierarchical M2 + ff", loads: [10]}
  linear: {controller: linear, label: linear baseline, loads: [10]}
  linear_ff: {controller: linear, options: {feedforward: true}, label: linear + ff, loads: [10]}
  matched: {controller: matched-linear, preset: documented, options: {feedforward: true},
            label: "matched-gain linear (K_i + g_i S_i) + ff", loads: [10]}
figures:
  - {file: fig6_10_hier2_position_response_10kg, thesis: "6.10", kind: response, variable: q, select: {case: hier2}}
  - {file: fig6_11_hier2_error_10kg, thesis: "6.11", kind: timeseries, variable: e_q, select: {case: hier2}}
  - {file: fig6_12_hier2_velocity_response_10kg, thesis: "6.12", kind: response, variable: qd, select: {case: hier2}}
  - {file: fig6_13_hier2_acceleration_response_10kg, thesis: "6.13", kind: response, variable: qdd, select: {case: hier2}}
  - {file: fig6_14_hier2_input_10kg, thesis: "6.14", kind: timeseries, variable: u, select: {case: hier2}}
  - {file: fig6_14b_hier2_coordinator_10kg, kind: timeseries, variable: coord, select: {case: hier2},
     caption: "The coordinator's interconnection compensation u_U2, held between its samples (T_c = 0.01 s)."}
claims:
  - id: 13a
    text: "Satisfactory tracking: max position error at most half the linear baseline's on every joint."
    source: thesis [S-abs]; threshold [C]
    expect: none
    rule: {type: ratio, num: {case: hier2}, den: {case: linear}, value: max_e_q, op: "<=", threshold: 0.5}
  - id: 13b
    text: "Smooth inputs: total variation of u at most 50 V/s."
    source: manipctl behaviour target (threshold)
    expect: none
    ideal: none
    rule: {type: bound, select: {case: hier2}, value: tv_u_per_s, op: "<=", threshold: 50.0}
  - id: 13c
    text: "The method-2 design is certified on puma3 0-20 kg (lambda_min(W_H2) > 0, finite eta_H2)."
    source: thesis §6.4.3
    expect: none
    rule:
      part_of: 3e
      type: certificate
      select: {case: hier2}
      require: [{field: test_matrix_min_eig, op: ">", value: 0}, {field: holds, op: "==", value: true}]
  - id: 13d
    text: "13a judged against the linear law with the same feed-forward (linear + ff): Method 2's max position error is at most 0.1 x of it on every joint. Measured (full mode): 0.091 / 0.043 / 0.052 with the encoder (0.053 / 0.043 / 0.047 with ideal sensing)."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, num: {case: hier2}, den: {case: linear_ff}, value: max_e_q, op: "<=", threshold: 0.1}
  - id: 13e
    text: "Judged against a linear law of the same gain: Method 2 beats the matched-gain linear law (K_i + g_i S_i, + the same ff, every 1 ms) on every joint. Measured (full mode): 1.24 / 0.93 / 0.98 of its error with the encoder, 0.914 / 0.940 / 0.913 with ideal sensing."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: ratio, num: {case: hier2}, den: {case: matched}, value: max_e_q, op: "<", threshold: 1.0}
  - id: 13f
    text: "Method 2's advantage over the matched-gain linear law is under 10 % on every joint (13e's ratios within 1 +- 0.1): the high gain does the work, the coordinator (T_c = 0.01 s) adds the last few per cent."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: ratio, num: {case: hier2}, den: {case: matched}, value: max_e_q, op: within, threshold: 0.1}
