# Case study 6 of docs/methods.md §9.2: the Lyapunov weighting Q_i = q I_3 of the local law.
id: 6
name: local_q
title: Local controller with different weighting matrices Q_i
thesis: {section: "4.5.3.3", figures: "4.26-4.29"}
summary: >
  Q_i = q I_3 (in the scaled error coordinates) sets P_i and with it the switching direction B_i^T P_i x~_i of
  the robust term. Constant thesis eps, ratio bounds, omega_c = 100, feed-forward on, 10 kg; q = 1, 1.1, 2, 5.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  qscan: {controller: local, preset: documented, options: {boundary_layer: constant, feedforward: true},
          label: "local + ff, constant thesis eps", loads: [10], vary: {q_scale: [1, 1.1, 2, 5]}}
figures:
  - {file: fig4_26_local_error_joint1_q, thesis: "4.26", kind: timeseries, variable: e_q, select: {case: qscan},
     joints: [waist]}
  - {file: fig4_27_local_error_joint2_q, thesis: "4.27", kind: timeseries, variable: e_q, select: {case: qscan},
     joints: [shoulder]}
  - {file: fig4_28_local_error_joint3_q, thesis: "4.28", kind: timeseries, variable: e_q, select: {case: qscan},
     joints: [elbow]}
  - {file: fig4_29_local_input_q1.1, thesis: "4.29", kind: timeseries, variable: u, select: {case: qscan, q_scale: 1.1}}
  - {file: fig4_29b_local_q_trend, kind: trend, x: q_scale, metrics: [max_e_q, max_u], select: {case: qscan},
     log_x: true, caption: "Error and peak input against q: a larger Q_i lowers the error; the peak input hardly moves."}
claims:
  - id: 6a
    text: q = 2 beats q = 1 (smaller max position error on every joint).
    source: manipctl behaviour target
    expect: holds
    rule: {type: ratio, num: {case: qscan, q_scale: 2}, den: {case: qscan, q_scale: 1}, value: max_e_q, op: "<",
           threshold: 1.0}
  - id: 6b
    text: "A larger Q_i acts like a higher gain: the error falls monotonically as q grows (1, 1.1, 2, 5)."
    source: thesis [R]
    expect: none
    rule: {type: monotone, resolution: 0.01, select: {case: qscan}, over: q_scale, direction: decreasing, value: max_e_q}
  - id: 6c
    text: "... at the price of larger inputs: RMS u at q = 5 at least 1 % above that at q = 1 on some joint."
    source: thesis [R]
    expect: none
    rule: {type: ratio, num: {case: qscan, q_scale: 5}, den: {case: qscan, q_scale: 1}, value: rms_u, op: ">=",
           threshold: 1.01, quantifier: any}
  - id: 6d
    text: "No chattering at any q: total variation of u at most 50 V/s."
    source: manipctl behaviour target (threshold); an independent prototype (docs/methods.md §13.4) saw chattering at q = 5
    expect: none
    ideal: none
    rule: {type: bound, select: {case: qscan}, value: tv_u_per_s, op: "<=", threshold: 50.0}
