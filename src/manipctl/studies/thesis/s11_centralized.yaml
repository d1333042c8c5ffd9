# Case study 11 of docs/methods.md §9.2: decentralized (local, global) against the centralized law.
id: 11
name: centralized
title: Decentralized versus centralized control
thesis: {section: "5.4.5", figures: "5.26-5.31"}
summary: >
  The centralized comparison law (docs/methods.md §6: a 3N-dimensional Corless-Leitmann tracking controller that uses the
  whole state and a nominal input matrix) against the local and global laws, all with the §13.3 options and the
  feed-forward, at 10 and 20 kg. The decentralized laws use 3 of the 9 states each; the centralized law all 9.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff, loads: [10, 20]}
  global: {controller: global, preset: documented, options: {feedforward: true}, label: global + ff, loads: [10, 20]}
  central: {controller: centralized, preset: documented, options: {feedforward: true}, label: centralized,
            loads: [10, 20]}
figures:
  - {file: fig5_26_error_joint1_methods_10kg, thesis: "5.26", kind: timeseries, variable: e_q,
     select: {case: [local, global, central], payload: 10}, joints: [waist]}
  - {file: fig5_27_error_joint2_methods_10kg, thesis: "5.27", kind: timeseries, variable: e_q,
     select: {case: [local, global, central], payload: 10}, joints: [shoulder]}
  - {file: fig5_28_error_joint3_methods_10kg, thesis: "5.28", kind: timeseries, variable: e_q,
     select: {case: [local, global, central], payload: 10}, joints: [elbow]}
  - {file: fig5_29_error_joint1_methods_20kg, thesis: "5.29", kind: timeseries, variable: e_q,
     select: {case: [local, global, central], payload: 20}, joints: [waist]}
  - {file: fig5_30_error_joint2_methods_20kg, thesis: "5.30", kind: timeseries, variable: e_q,
     select: {case: [local, global, central], payload: 20}, joints: [shoulder]}
  - {file: fig5_31_error_joint3_methods_20kg, thesis: "5.31", kind: timeseries, variable: e_q,
     select: {case: [local, global, central], payload: 20}, joints: [elbow]}
  - {file: fig5_31b_methods_max_error, kind: bar, metrics: [max_e_q], select: {case: [local, global, central]},
     log_y: true, caption: "Max position error of each law at 10 and 20 kg (log scale)."}
claims:
  - id: 11a
    text: The centralized design's input-gain uncertainty kappa is below 1 (a valid rho exists).
    source: manipctl behaviour target; reference values of an independent prototype (docs/methods.md §13.4)
    expect: holds
    rule: {type: certificate, select: {case: central}, require: [{field: input_gain_kappa, op: "<", value: 1.0}]}
  - id: 11b
    text: "The decentralized laws are comparable to the centralized one: max error within 3 x the centralized law's, every joint and load."
    source: manipctl behaviour target; thesis [R]
    expect: holds
    rule: {type: ratio, num: {case: [local, global]}, den: {case: central}, value: max_e_q, op: "<=", threshold: 3.0}
  - id: 11c
    text: The centralized law, using the whole state, tracks better than the local law (smaller max error on every joint).
    source: thesis [R]; an independent prototype (docs/methods.md §13.4) found it is not better
    expect: fails
    rule: {type: ratio, num: {case: central}, den: {case: local}, value: max_e_q, op: "<", threshold: 1.0}
