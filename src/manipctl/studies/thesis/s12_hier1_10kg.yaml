# Case study 12 of docs/methods.md §9.2: hierarchical control, method 1 (Ch. 6), at 10 kg.
id: 12
name: hier1_10kg
title: Hierarchical control, method 1, at 10 kg
thesis: {section: "6.5.1", figures: "6.5-6.9"}
summary: >
  Method 1 (docs/methods.md §7.1): linear local controllers u = -K_i x~_i at the control rate and a coordinator that, every
  T_c = 0.01 s, evaluates the bound rho_U1i of ALL the lumped uncertainty of each subsystem and sends the held
  correction -rho sat(mu/eps). §13.3 options (ratio bounds, omega_c = 100, sampling-aware layer) with the
  feed-forward, 10 kg.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  hier1: {controller: hier1, preset: documented, options: {feedforward: true, coordinator_period_s: 0.01},
          label: "hierarchical M1 + ff", loads: [10]}
  linear: {controller: linear, label: linear baseline, loads: [10]}
  linear_ff: {controller: linear, options: {feedforward: true}, label: linear + ff, loads: [10]}
  matched: {controller: matched-linear, preset: documented, options: {feedforward: true},
            label: "matched-gain linear (K_i + g_i S_i) + ff", loads: [10]}
figures:
  - {file: fig6_05_hier1_position_response_10kg, thesis: "6.5", kind: response, variable: q, select: {case: hier1}}
  - {file: fig6_06_hier1_error_10kg, thesis: "6.6", kind: timeseries, variable: e_q, select: {case: hier1}}
  - {file: fig6_07_hier1_velocity_response_10kg, thesis: "6.7", kind: response, variable: qd, select: {case: hier1}}
  - {file: fig6_08_hier1_acceleration_response_10kg, thesis: "6.8", kind: response, variable: qdd, select: {case: hier1}}
  - {file: fig6_09_hier1_input_10kg, thesis: "6.9", kind: timeseries, variable: u, select: {case: hier1}}
  - {file: fig6_09b_hier1_coordinator_10kg, kind: timeseries, variable: coord, select: {case: hier1},
     caption: "The coordinator's correction u_U1, held between its samples (T_c = 0.01 s)."}
claims:
  - id: 12a
    text: "Satisfactory tracking: max position error at most half the linear baseline's on every joint."
    source: thesis [S-abs]; threshold [C]
    expect: none
    rule: {type: ratio, num: {case: hier1}, den: {case: linear}, value: max_e_q, op: "<=", threshold: 0.5}
  - id: 12b
    text: "Smooth inputs: total variation of u at most 50 V/s."
    source: manipctl behaviour target (threshold)
    expect: none
    ideal: none
    rule: {type: bound, select: {case: hier1}, value: tv_u_per_s, op: "<=", threshold: 50.0}
  - id: 12c
    text: "The method-1 design is certified on puma3 0-20 kg (continuous-time radius eta_H1 finite)."
    source: thesis §6.3 (no formal guarantee with sampling)
    expect: none
    rule: {type: certificate, part_of: 3e, select: {case: hier1}, require: [{field: holds, op: "==", value: true}]}
  - id: 12d
    text: "12a judged against the linear law with the same feed-forward (linear + ff) instead of the baseline without it: Method 1's max position error is still at most half of it on every joint. Measured (full mode, waist / shoulder / elbow): with the encoder 0.537 / 0.325 / 0.364, with ideal sensing 0.385 / 0.325 / 0.350."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: ratio, num: {case: hier1}, den: {case: linear_ff}, value: max_e_q, op: "<=", threshold: 0.5}
  - id: 12e
    text: "Judged against a linear law of the same gain: the matched-gain linear law (the local law's K_i + g_i S_i, + the same ff, applied every 1 ms control period) tracks better than Method 1 on every joint. Method 1's robust term is computed by its coordinator and held for T_c = 0.01 s; measured (full mode): Method 1's error is 7.27 / 7.06 / 6.83 x the matched law's with the encoder (6.60 / 7.17 / 6.85 with ideal sensing)."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, num: {case: hier1}, den: {case: matched}, value: max_e_q, op: ">", threshold: 1.0}
