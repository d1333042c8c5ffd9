# Case study 10 of docs/methods.md §9.2: weighting matrices of the global law; Table 5-2 (eta_G per Q).
id: 10
name: global_q
title: Global controller with different weighting matrices Q_i (Table 5-2)
thesis: {section: "5.4.4", figures: "5.22-5.25"}
summary: >
  Q_i = q I_3 for the global law (constant thesis eps, ratio bounds, omega_c = 100, feed-forward) at 10 kg, and
  the certified radius eta_G against q (Table 5-2) on puma3 and puma3-hd.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  qscan: {controller: global, preset: documented, options: {boundary_layer: constant, feedforward: true},
          label: "global + ff, constant thesis eps", loads: [10], vary: {q_scale: [1, 1.1, 2, 5]}}
  eta_p3: {kind: design, controller: global, preset: documented, options: {boundary_layer: constant, feedforward: true},
           label: "global, puma3, §13.3 bounds", vary: {q_scale: [0.5, 1, 1.1, 1.5, 2, 5]}}
  eta_hd: {kind: design, controller: global, preset: documented, options: {boundary_layer: constant, feedforward: true},
           robot: puma3-hd, payload_range: [0, 2.5], label: "global, puma3-hd, §13.3 bounds",
           vary: {q_scale: [0.5, 1, 1.1, 1.5, 2, 5]}}
  eta_hd_lit: {kind: design, controller: global, preset: literal, robot: puma3-hd, payload_range: [0, 2.5],
               label: "global, puma3-hd, literal", vary: {q_scale: [0.5, 1, 1.1, 1.5, 2, 5]}}
tables:
  - name: table5_2
    title: "Table 5-2 analogue: certified radius eta_G of the global law for Q_i = q I_3"
    rows: q_scale
    columns:
      - {label: "puma3 0-20 kg, §13.3 bounds", select: {case: eta_p3}, values: [cert.eta, cert.test_matrix_min_eig, cert.holds]}
      - {label: "puma3-hd 0-2.5 kg, §13.3 bounds", select: {case: eta_hd}, values: [cert.eta, cert.holds]}
      - {label: "puma3-hd 0-2.5 kg, literal", select: {case: eta_hd_lit}, values: [cert.eta, cert.holds]}
      - {label: "puma3 10 kg, simulated", select: {case: qscan}, values: [max_e_q]}
    note: eta in scaled error coordinates (bounds every joint's position error); thesis eps (0.25, 0.2, 0.54).
figures:
  - {file: fig5_22_global_error_joint1_q, thesis: "5.22", kind: timeseries, variable: e_q, select: {case: qscan},
     joints: [waist]}
  - {file: fig5_23_global_error_joint2_q, thesis: "5.23", kind: timeseries, variable: e_q, select: {case: qscan},
     joints: [shoulder]}
  - {file: fig5_24_global_error_joint3_q, thesis: "5.24", kind: timeseries, variable: e_q, select: {case: qscan},
     joints: [elbow]}
  - {file: fig5_25_global_input_q1.1, thesis: "5.25", kind: timeseries, variable: u, select: {case: qscan, q_scale: 1.1}}
claims:
  - id: 10a
    text: eta_G decreases as Q_i increases (puma3-hd, q = 0.5 ... 5).
    source: thesis [R] (Table 5-2)
    expect: none
    rule: {type: monotone, counts: check, select: {case: eta_hd}, over: q_scale, direction: decreasing, value: cert.eta}
  - id: 10b
    text: q = 2 beats q = 1 for the global law (smaller max position error on every joint).
    source: manipctl behaviour target
    expect: holds
    rule: {type: ratio, num: {case: qscan, q_scale: 2}, den: {case: qscan, q_scale: 1}, value: max_e_q, op: "<",
           threshold: 1.0}
  - id: 10c
    text: The error falls monotonically as q grows (1, 1.1, 2, 5).
    source: thesis [R]
    expect: none
    rule: {type: monotone, resolution: 0.01, select: {case: qscan}, over: q_scale, direction: decreasing, value: max_e_q}
  - id: 10d
    text: The global design on puma3 0-20 kg is certified (finite eta_G) for every Q_i.
    source: thesis (Table 5-2); reference values of an independent prototype (docs/methods.md §13.2-§13.3)
    expect: fails
    rule: {type: certificate, part_of: 3e, select: {case: eta_p3}, require: [{field: holds, op: "==", value: true}]}
