# Case study 7 of docs/methods.md §9.2: the local (Ch. 4) and global (Ch. 5) decentralized laws at 10 kg.
id: 7
name: local_vs_global
title: Local versus global decentralized controller
thesis: {section: "5.4.1", figures: "5.2-5.7"}
summary: >
  The global law bounds all lumped uncertainty of subsystem i (local, interconnection, input coupling, gravity,
  trajectory terms) in rho_Gi; the local law only the local part. Compared in the §13.3 configuration (sampled
  layer), with the feed-forward, and with constant layers at 0.01 x the thesis eps (where the two laws differ).
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  local: {controller: local, preset: documented, label: local, loads: [10]}
  global: {controller: global, preset: documented, label: global, loads: [10]}
  local_ff: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff, loads: [10]}
  global_ff: {controller: global, preset: documented, options: {feedforward: true}, label: global + ff, loads: [10]}
  local_c: {controller: local, preset: documented, options: {boundary_layer: constant, feedforward: true},
            label: "local + ff, constant eps", loads: [10, 20], vary: {eps_scale: [0.01]}}
  global_c: {controller: global, preset: documented, options: {boundary_layer: constant, feedforward: true},
             label: "global + ff, constant eps", loads: [10, 20], vary: {eps_scale: [0.01]}}
figures:
  - {file: fig5_02_local_vs_global_error_joint1, thesis: "5.2", kind: timeseries, variable: e_q,
     select: {case: [local, global, local_c, global_c], payload: 10}, joints: [waist]}
  - {file: fig5_03_local_vs_global_error_joint2, thesis: "5.3", kind: timeseries, variable: e_q,
     select: {case: [local, global, local_c, global_c], payload: 10}, joints: [shoulder]}
  - {file: fig5_04_local_vs_global_error_joint3, thesis: "5.4", kind: timeseries, variable: e_q,
     select: {case: [local, global, local_c, global_c], payload: 10}, joints: [elbow]}
  - {file: fig5_05_global_velocity_response, thesis: "5.5", kind: response, variable: qd, select: {case: global}}
  - {file: fig5_06_global_acceleration_response, thesis: "5.6", kind: response, variable: qdd, select: {case: global}}
  - {file: fig5_07_global_input, thesis: "5.7", kind: timeseries, variable: u, select: {case: global}}
  - {file: fig5_04b_local_vs_global_position_response, kind: response, variable: q, select: {case: [local, global]},
     caption: "Position responses of both laws (sampled layer): on this scale they coincide with the desired motion."}
claims:
  - id: 7a
    text: Global is never worse than local by more than 2 % (max position error, every joint, every configuration and load).
    source: manipctl behaviour target
    expect: holds
    rule: {type: ratio, pairs: [[global, local], [global_ff, local_ff], [global_c, local_c]], value: max_e_q,
           op: "<=", threshold: 1.02}
  - id: 7b
    text: "Global tracks better than local (strictly smaller max error on every joint), with constant eps."
    source: thesis [S-abs, R] (smaller UUB set)
    expect: none
    rule: {type: ratio, resolution: 0.01, pairs: [[global_c, local_c]], value: max_e_q, op: "<", threshold: 1.0}
  - id: 7c
    text: "Global tracks better than local (strictly smaller max error on every joint), with the sampled boundary layer of docs/methods.md §13.3."
    source: thesis [S-abs, R]
    expect: none
    rule: {type: ratio, pairs: [[global, local], [global_ff, local_ff]], value: max_e_q, op: "<", threshold: 1.0}
notes:
  - "With the sampling-aware layer both laws stay inside their boundary layers, where the law is the linear high-gain
    term -g_i s_i on s_i = B_i^T P_i x~_i, independent of rho: local and global then give the same run to the bit
    (claim 7c), as docs/methods.md §13.3 warns ('the gain shaping, not the bound rho, is what beats the baseline')."
