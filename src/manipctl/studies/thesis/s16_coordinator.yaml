# Case study 16 of docs/methods.md §9.2: coordinator sampling period T_c of the hierarchical methods.
id: 16
name: coordinator
title: Hierarchical methods with a slower coordinator (T_c)
thesis: {section: "6.5.5", figures: "6.31-6.48"}
summary: >
  The coordinator samples the global state every T_c and holds its output (ZOH). T_c = 0.05 s and 0.1 s (the
  thesis's) against the fast 0.01 s reference; methods 1 and 2 with the §13.3 options and the feed-forward,
  20 kg.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  hier1: {controller: hier1, preset: documented, options: {feedforward: true}, label: "hierarchical M1 + ff",
          loads: [20], vary: {coordinator_period_s: [0.01, 0.05, 0.1]}}
  hier2: {controller: hier2, preset: documented, options: {feedforward: true}, label: "hierarchical M2 + ff",
          loads: [20], vary: {coordinator_period_s: [0.01, 0.05, 0.1]}}
figures:
  - {file: fig6_31_hier1_error_joint1_Tc, thesis: "6.31", kind: timeseries, variable: e_q, select: {case: hier1},
     joints: [waist]}
  - {file: fig6_32_hier1_error_joint2_Tc, thesis: "6.32", kind: timeseries, variable: e_q, select: {case: hier1},
     joints: [shoulder]}
  - {file: fig6_33_hier1_error_joint3_Tc, thesis: "6.33", kind: timeseries, variable: e_q, select: {case: hier1},
     joints: [elbow]}
  - {file: fig6_34_hier1_velocity_error_Tc, thesis: "6.34", kind: timeseries, variable: e_qd, select: {case: hier1}}
  - {file: fig6_35_hier1_acceleration_error_Tc, thesis: "6.35", kind: timeseries, variable: e_qdd,
     select: {case: hier1}}
  - {file: fig6_36_hier1_input_Tc0.05, thesis: "6.36", kind: timeseries, variable: u,
     select: {case: hier1, coordinator_period_s: 0.05}}
  - {file: fig6_37_hier1_input_Tc0.1, thesis: "6.37", kind: timeseries, variable: u,
     select: {case: hier1, coordinator_period_s: 0.1}}
  - {file: fig6_38_hier2_error_joint1_Tc, thesis: "6.38", kind: timeseries, variable: e_q, select: {case: hier2},
     joints: [waist]}
  - {file: fig6_39_hier2_error_joint2_Tc, thesis: "6.39", kind: timeseries, variable: e_q, select: {case: hier2},
     joints: [shoulder]}
  - {file: fig6_40_hier2_error_joint3_Tc, thesis: "6.40", kind: timeseries, variable: e_q, select: {case: hier2},
     joints: [elbow]}
  - {file: fig6_41_hier2_velocity_response_Tc0.05, thesis: "6.41", kind: response, variable: qd,
     select: {case: hier2, coordinator_period_s: 0.05}}
  - {file: fig6_42_hier2_velocity_response_Tc0.1, thesis: "6.42", kind: response, variable: qd,
     select: {case: hier2, coordinator_period_s: 0.1}}
  - {file: fig6_43_hier2_velocity_error_Tc, thesis: "6.43", kind: timeseries, variable: e_qd, select: {case: hier2}}
  - {file: fig6_44_hier2_acceleration_response_Tc0.05, thesis: "6.44", kind: response, variable: qdd,
     select: {case: hier2, coordinator_period_s: 0.05}}
  - {file: fig6_45_hier2_acceleration_response_Tc0.1, thesis: "6.45", kind: response, variable: qdd,
     select: {case: hier2, coordinator_period_s: 0.1}}
  - {file: fig6_46_hier2_acceleration_error_Tc, thesis: "6.46", kind: timeseries, variable: e_qdd,
     select: {case: hier2}}
  - {file: fig6_47_hier2_input_Tc0.05, thesis: "6.47", kind: timeseries, variable: u,
     select: {case: hier2, coordinator_period_s: 0.05}}
  - {file: fig6_48_hier2_input_Tc0.1, thesis: "6.48", kind: timeseries, variable: u,
     select: {case: hier2, coordinator_period_s: 0.1}}
  - {file: fig6_48b_hier1_coordinator_Tc0.1, kind: timeseries, variable: coord,
     select: {case: hier1, coordinator_period_s: 0.1},
     caption: "Method 1's coordinator output at T_c = 0.1 s: it steps at every coordinator sample."}
  - {file: fig6_48c_Tc_trend, kind: trend, x: coordinator_period_s, metrics: [max_e_q], select: {case: [hier1, hier2]},
     log_y: true, caption: "Max position error against the coordinator period, both methods."}
claims:
  - id: 16a
    text: "A slower coordinator degrades method 1: its max error at T_c = 0.1 s is at least 1.5 x that at 0.01 s, on every joint."
    source: manipctl behaviour target; thesis [R]
    expect: holds
    rule: {type: ratio, num: {case: hier1, coordinator_period_s: 0.1}, den: {case: hier1, coordinator_period_s: 0.01},
           value: max_e_q, op: ">=", threshold: 1.5}
  - id: 16b
    text: "Method 2 is less sensitive: its max error at T_c = 0.1 s is at most 1.2 x that at 0.01 s, on every joint."
    source: manipctl behaviour target; thesis [R]
    expect: holds
    rule: {type: ratio, num: {case: hier2, coordinator_period_s: 0.1}, den: {case: hier2, coordinator_period_s: 0.01},
           value: max_e_q, op: "<=", threshold: 1.2}
  - id: 16c
    text: Method 2's max error is at most half of method 1's at T_c = 0.05 and 0.1 s, on every joint.
    source: manipctl behaviour target
    expect: holds
    rule: {type: ratio, num: {case: hier2, coordinator_period_s: [0.05, 0.1]}, den: {case: hier1}, value: max_e_q,
           op: "<=", threshold: 0.5}
  - id: 16d
    text: Method 1's error grows monotonically with T_c (0.01, 0.05, 0.1 s).
    source: thesis [R]
    expect: none
    rule: {type: monotone, select: {case: hier1}, over: coordinator_period_s, direction: increasing, value: max_e_q}
