# Case study 9 of docs/methods.md §9.2: boundary-layer sets of the global law; Table 5-1 (eta_G per eps set).
id: 9
name: global_eps
title: Global controller with different boundary layers eps (Table 5-1)
thesis: {section: "5.4.3", figures: "5.16-5.21"}
summary: >
  The five eps sets of the thesis with the global law (constant layers, ratio bounds, omega_c = 100, feed-forward)
  at 10 kg, a scan of the thesis set scaled down to 0.001 at 20 kg, and the certified radius eta_G of every set
  (Table 5-1) on puma3 (0-20 kg) and on the heavy-drive puma3-hd (0-2.5 kg, docs/methods.md §13.5), where the certificate holds.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  sets: {controller: global, preset: documented, options: {boundary_layer: constant, feedforward: true},
         label: "global + ff, constant eps", loads: [10],
         vary: {eps: [[0.25, 0.2, 0.54], [0.2, 0.15, 0.5], [0.6, 0.3, 0.7], [0.4, 0.15, 0.5], [0.4, 0.3, 0.5]]}}
  scan: {controller: global, preset: documented, options: {boundary_layer: constant, feedforward: true},
         label: "global + ff, constant eps", loads: [20], vary: {eps_scale: [1, 0.1, 0.01, 0.001]}}
  eta_p3: {kind: design, controller: global, preset: documented, options: {boundary_layer: constant, feedforward: true},
           label: "global, puma3, §13.3 bounds",
           vary: {eps: [[0.25, 0.2, 0.54], [0.2, 0.15, 0.5], [0.6, 0.3, 0.7], [0.4, 0.15, 0.5], [0.4, 0.3, 0.5]]}}
  eta_hd: {kind: design, controller: global, preset: documented, options: {boundary_layer: constant, feedforward: true},
           robot: puma3-hd, payload_range: [0, 2.5], label: "global, puma3-hd, §13.3 bounds",
           vary: {eps: [[0.25, 0.2, 0.54], [0.2, 0.15, 0.5], [0.6, 0.3, 0.7], [0.4, 0.15, 0.5], [0.4, 0.3, 0.5]]}}
  eta_hd_lit: {kind: design, controller: global, preset: literal, robot: puma3-hd, payload_range: [0, 2.5],
               label: "global, puma3-hd, literal",
               vary: {eps: [[0.25, 0.2, 0.54], [0.2, 0.15, 0.5], [0.6, 0.3, 0.7], [0.4, 0.15, 0.5], [0.4, 0.3, 0.5]]}}
tables:
  - name: table5_1
    title: "Table 5-1 analogue: certified radius eta_G of the global law for each eps set"
    rows: eps
    columns:
      - {label: "puma3 0-20 kg, §13.3 bounds", select: {case: eta_p3}, values: [cert.eta, cert.test_matrix_min_eig, cert.holds]}
      - {label: "puma3-hd 0-2.5 kg, §13.3 bounds", select: {case: eta_hd}, values: [cert.eta, cert.holds]}
      - {label: "puma3-hd 0-2.5 kg, literal", select: {case: eta_hd_lit}, values: [cert.eta, cert.holds]}
      - {label: "puma3 10 kg, simulated", select: {case: sets}, values: [max_e_q]}
    note: >
      eta is the ultimate-boundedness radius in the scaled error coordinates (it bounds every joint's position
      error). On puma3 0-20 kg the rho system fails its M-matrix test (input coupling), so no eps gives a
      certificate. On puma3-hd the certificate holds for every set, but at the thesis eps the ball is several
      radians wide: valid and useless, as docs/methods.md §13.5 says.
figures:
  - {file: fig5_16_global_error_joint1_eps, thesis: "5.16", kind: timeseries, variable: e_q, select: {case: sets},
     joints: [waist]}
  - {file: fig5_17_global_error_joint2_eps, thesis: "5.17", kind: timeseries, variable: e_q, select: {case: sets},
     joints: [shoulder]}
  - {file: fig5_18_global_error_joint3_eps, thesis: "5.18", kind: timeseries, variable: e_q, select: {case: sets},
     joints: [elbow]}
  - {file: fig5_19_global_input_eps_0.6_0.3_0.7, thesis: "5.19", kind: timeseries, variable: u,
     select: {case: sets, eps: [0.6, 0.3, 0.7]}}
  - {file: fig5_20_global_input_eps_0.4_0.15_0.5, thesis: "5.20", kind: timeseries, variable: u,
     select: {case: sets, eps: [0.4, 0.15, 0.5]}}
  - {file: fig5_21_global_input_eps_0.4_0.3_0.5, thesis: "5.21", kind: timeseries, variable: u,
     select: {case: sets, eps: [0.4, 0.3, 0.5]}}
  - {file: fig5_21b_global_eps_trend, kind: trend, x: eps_scale, metrics: [max_e_q, tv_u_per_s], select: {case: scan},
     log_x: true, log_y: true,
     caption: "Error and input activity of the global law against eps (20 kg): the error falls with eps; the input activity rises slowly."}
claims:
  - id: 9a
    text: "eta_G grows like sqrt(sum eps): eta_G / sqrt(sum eps) is the same for every set (puma3-hd, where the certificate holds), within 1 %."
    source: thesis [R] (Table 5-1)
    expect: none
    rule: {type: proportional, counts: check, select: {case: eta_hd}, value: cert.eta, over: eps, transform: sqrt_sum,
           tolerance: 0.01}
  - id: 9b
    text: The global design on puma3 0-20 kg is certified (finite eta_G) for the thesis eps sets.
    source: thesis (Table 5-1); an independent prototype (docs/methods.md §13.2-§13.3) finds no certificate on puma3 0-20 kg
    expect: fails
    rule: {type: certificate, part_of: 3e, select: {case: eta_p3}, require: [{field: holds, op: "==", value: true}]}
  - id: 9c
    text: With constant eps the global law's error falls monotonically as eps shrinks from 1x to 0.001x the thesis set.
    source: manipctl behaviour target; thesis [R]
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: monotone, select: {case: scan}, over: eps_scale, direction: increasing, value: max_e_q}
  - id: 9d
    text: "Trade-off: smaller eps costs input activity (total variation of u at 0.001x eps at least 1.5 x that at 1x, on some joint)."
    source: thesis [R]
    expect: none
    rule: {type: ratio, num: {case: scan, eps_scale: 0.001}, den: {case: scan, eps_scale: 1}, value: tv_u_per_s,
           op: ">=", threshold: 1.5, quantifier: any}
notes:
  - "Fig. 5.21's caption reads (0.4, 0.3, 0.5) and Fig. 5.20's (0.4, 0.15, 0.5) (docs/methods.md §12.16): both are simulated."
