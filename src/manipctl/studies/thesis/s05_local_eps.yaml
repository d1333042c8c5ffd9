# Case study 5 of docs/methods.md §9.2: boundary-layer (eps) sets of the local law.
id: 5
name: local_eps
title: Local controller with different boundary layers eps
thesis: {section: "4.5.3.2", figures: "4.20-4.25"}
summary: >
  The boundary layer eps_i of the saturating robust term trades accuracy against input activity. With the
  sampling-aware layer of docs/methods.md §13.3 the layer is set by the sampling period, so this study uses constant
  layers (bounds: ratio, error_scaling 100, boundary_layer constant): the thesis sets (0.25, 0.2, 0.54) and
  (0.2, 0.15, 0.5), and the thesis set scaled by 0.1, 0.01 and 0.001, with and without the feed-forward, at 20 kg.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  scan_ff: {controller: local, preset: documented, options: {boundary_layer: constant, feedforward: true},
            label: "local + ff, constant eps", loads: [20], vary: {eps_scale: [1, 0.1, 0.01, 0.001]}}
  set2_ff: {controller: local, preset: documented, options: {boundary_layer: constant, feedforward: true},
            label: "local + ff, constant eps", loads: [20], vary: {eps: [[0.2, 0.15, 0.5]]}}
  scan: {controller: local, preset: documented, options: {boundary_layer: constant},
         label: "local, constant eps, no ff", loads: [20], vary: {eps_scale: [1, 0.1, 0.01, 0.001]}}
figures:
  - {file: fig4_20_local_error_joint1_eps, thesis: "4.20", kind: timeseries, variable: e_q,
     select: {case: [scan_ff, set2_ff]}, joints: [waist]}
  - {file: fig4_21_local_error_joint2_eps, thesis: "4.21", kind: timeseries, variable: e_q,
     select: {case: [scan_ff, set2_ff]}, joints: [shoulder]}
  - {file: fig4_22_local_error_joint3_eps, thesis: "4.22", kind: timeseries, variable: e_q,
     select: {case: [scan_ff, set2_ff]}, joints: [elbow]}
  - {file: fig4_23_local_input_eps_thesis_set, thesis: "4.23", kind: timeseries, variable: u,
     select: {case: scan_ff, eps_scale: 1}}
  - {file: fig4_24_local_input_eps_set2, thesis: "4.24", kind: timeseries, variable: u, select: {case: set2_ff}}
  - {file: fig4_25_local_input_eps_x0.001, thesis: "4.25", kind: timeseries, variable: u,
     select: {case: scan_ff, eps_scale: 0.001}}
  - {file: fig4_25b_local_input_eps_x0.001_no_ff, kind: timeseries, variable: u, select: {case: scan, eps_scale: 0.001},
     caption: "Without the feed-forward the robust term does all the work: at 0.001 x the thesis eps it chatters and saturates (compare fig4_25)."}
  - {file: fig4_25c_local_eps_trend, kind: trend, x: eps_scale, metrics: [max_e_q, tv_u_per_s],
     select: {case: [scan_ff, scan]}, log_x: true, log_y: true,
     caption: "Error and input activity against the boundary layer: the error falls as eps shrinks; the input activity only explodes without the feed-forward."}
claims:
  - id: 5a
    text: With constant eps (and the feed-forward), the error falls monotonically as eps shrinks from 1x to 0.001x the thesis set.
    source: manipctl behaviour target; thesis [R] (eta_L grows with sqrt(sum eps))
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: monotone, select: {case: scan_ff}, over: eps_scale, direction: increasing, value: max_e_q}
  - id: 5b
    text: Without the feed-forward the error also falls monotonically as eps shrinks.
    source: thesis [R]
    expect: none
    rule: {type: monotone, select: {case: scan}, over: eps_scale, direction: increasing, value: max_e_q}
  - id: 5c
    text: "The second thesis set (0.2, 0.15, 0.5), smaller on every joint, tracks at least as well as (0.25, 0.2, 0.54)."
    source: thesis [R]
    expect: none
    rule: {type: ratio, resolution: 0.01, num: {case: set2_ff}, den: {case: scan_ff, eps_scale: 1}, value: max_e_q, op: "<=",
           threshold: 1.0}
  - id: 5d
    text: "Smaller eps gives harsher, chattering-like inputs (no feed-forward): total variation of u at 0.001x eps at least 1.5 x that at 1x, on some joint."
    source: thesis [R]
    expect: none
    rule: {type: ratio, num: {case: scan, eps_scale: 0.001}, den: {case: scan, eps_scale: 1}, value: tv_u_per_s,
           op: ">=", threshold: 1.5, quantifier: any}
  - id: 5f
    text: "The chattering of 5d is in the feedback's spectrum: at 0.001 x eps (no feed-forward) more than 30 % of the feedback's power (u - u_ff) lies above the joint's servo bandwidth on some joint."
    source: manipctl behaviour target (the effort split)
    expect: holds
    rule: {type: bound, select: {case: scan, eps_scale: 0.001}, value: hf_feedback_fraction, op: ">", threshold: 0.3,
           quantifier: any}
  - id: 5g
    text: "At the thesis eps (1 x) the same law does not chatter: less than 0.1 % of the feedback's power above the servo bandwidth on every joint."
    source: manipctl behaviour target (the effort split)
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: bound, select: {case: scan, eps_scale: 1}, value: hf_feedback_fraction, op: "<=", threshold: 1.0e-3}
  - id: 5e
    text: "Smaller eps gives harsher inputs also with the feed-forward on (same test as 5d)."
    source: thesis [R]
    expect: none
    ideal: none
    rule: {type: ratio, num: {case: scan_ff, eps_scale: 0.001}, den: {case: scan_ff, eps_scale: 1}, value: tv_u_per_s,
           op: ">=", threshold: 1.5, quantifier: any}
notes:
  - "eta_L (the certified radius) is infinite for every eps on puma3 0-20 kg: the local design has no certificate
    here (study 3), so the thesis's eta_L ~ sqrt(sum eps) can only be checked on puma3-hd (study 9, Table 5-1)."
