# Case study 15 of docs/methods.md §9.2: structural perturbations of the interconnections (connective stability).
id: 15
name: structural
title: Hierarchical methods under structural perturbations E
thesis: {section: "6.5.4", figures: "6.25-6.30"}
summary: >
  The plant's interconnections A_ij, B_ij (i != j) are multiplied by e_ij (docs/methods.md §7.4; factorised model-B plant);
  the controllers stay as designed for E = 1. Cases S0 (nominal), S1 (e = 0.5), S2 (decoupled), S3 (joint 1
  decoupled) lie in E in [0, 1], the thesis's range; S4 (e = 1.5) lies outside the design bounds. Methods 1 and 2
  with the §13.3 options and the feed-forward on puma3 at 20 kg, and on puma3-hd at 2.5 kg where their
  certificates hold.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  hier1: {controller: hier1, preset: documented, options: {feedforward: true}, label: "hierarchical M1 + ff",
          loads: [20], vary: {perturbation: [S0, S1, S2, S3, S4]}}
  hier2: {controller: hier2, preset: documented, options: {feedforward: true}, label: "hierarchical M2 + ff",
          loads: [20], vary: {perturbation: [S0, S1, S2, S3, S4]}}
  linear: {controller: linear, label: linear baseline, loads: [20]}
  linear_ff: {controller: linear, options: {feedforward: true}, label: linear + ff, loads: [20],
              vary: {perturbation: [S0, S1, S2, S3]}}
  matched: {controller: matched-linear, preset: documented, options: {feedforward: true},
            label: "matched-gain linear (K_i + g_i S_i) + ff", loads: [20], vary: {perturbation: [S0, S1, S2, S3]}}
  hd_hier1: {controller: hier1, preset: documented, options: {feedforward: true}, robot: puma3-hd,
             payload_range: [0, 2.5], label: "M1 + ff on puma3-hd", loads: [2.5],
             vary: {perturbation: [S0, S1, S2, S3, S4]}}
  hd_hier2: {controller: hier2, preset: documented, options: {feedforward: true}, robot: puma3-hd,
             payload_range: [0, 2.5], label: "M2 + ff on puma3-hd", loads: [2.5],
             vary: {perturbation: [S0, S1, S2, S3, S4]}}
figures:
  - {file: fig6_25_hier1_error_joint1_E, thesis: "6.25", kind: timeseries, variable: e_q,
     select: {case: hier1, perturbation: [S0, S1, S2, S3]}, joints: [waist]}
  - {file: fig6_26_hier1_error_joint2_E, thesis: "6.26", kind: timeseries, variable: e_q,
     select: {case: hier1, perturbation: [S0, S1, S2, S3]}, joints: [shoulder]}
  - {file: fig6_27_hier1_error_joint3_E, thesis: "6.27", kind: timeseries, variable: e_q,
     select: {case: hier1, perturbation: [S0, S1, S2, S3]}, joints: [elbow]}
  - {file: fig6_28_hier2_error_joint1_E, thesis: "6.28", kind: timeseries, variable: e_q,
     select: {case: hier2, perturbation: [S0, S1, S2, S3]}, joints: [waist]}
  - {file: fig6_29_hier2_error_joint2_E, thesis: "6.29", kind: timeseries, variable: e_q,
     select: {case: hier2, perturbation: [S0, S1, S2, S3]}, joints: [shoulder]}
  - {file: fig6_30_hier2_error_joint3_E, thesis: "6.30", kind: timeseries, variable: e_q,
     select: {case: hier2, perturbation: [S0, S1, S2, S3]}, joints: [elbow]}
  - {file: fig6_30b_S4_error, kind: timeseries, variable: e_q, select: {case: [hier1, hier2], perturbation: S4},
     caption: "S4 (interconnections x 1.5, outside the design bounds) at 20 kg: both methods lose the arm."}
  - {file: fig6_30c_puma3hd_hier2_error_E, kind: timeseries, variable: e_q, select: {case: hd_hier2},
     caption: "puma3-hd, method 2, all five E cases: the errors stay far inside the certified radius eta_H2."}
claims:
  - id: 15a
    text: For E in [0, 1] (S0-S3) both methods stay bounded, on puma3 and on puma3-hd.
    source: thesis [R] (connective stability)
    expect: none
    rule: {type: status, select: {case: [hier1, hier2, hd_hier1, hd_hier2], perturbation: [S0, S1, S2, S3]}}
  - id: 15b
    text: "For E in [0, 1] the errors stay small: at most half the linear baseline's (nominal plant, 20 kg) on every joint."
    source: thesis [R]; threshold [C]
    expect: none
    rule: {type: ratio, num: {case: [hier1, hier2], perturbation: [S0, S1, S2, S3]}, den: {case: linear},
           value: max_e_q, op: "<=", threshold: 0.5}
  - id: 15c
    text: On puma3-hd the errors stay inside the certified ball eta of each design for every E in [0, 1].
    source: "manipctl behaviour target (puma3-hd inside eta); thesis [R]"
    expect: holds
    rule: {type: inside_eta, select: {case: [hd_hier1, hd_hier2], perturbation: [S0, S1, S2, S3]}}
  - id: 15d
    text: "Robustness margin: with E = 1.5 (S4, outside the design bounds) both methods stay bounded on puma3 at 20 kg."
    source: docs/methods.md §7.4 [C] (exploratory)
    expect: none
    rule: {type: status, select: {case: [hier1, hier2], perturbation: S4}}
  - id: 15e
    text: "15b judged against the linear law with the same feed-forward on the same perturbed plant (linear + ff, S0-S3, 20 kg): both methods keep the errors at or below half of it on every joint. Measured (full mode): with the encoder Method 1 0.33-0.49 (the largest: S3, elbow), Method 2 0.043-0.082 (ideal sensing: 0.32-0.48, 0.042-0.054)."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, num: {case: [hier1, hier2], perturbation: [S0, S1, S2, S3]}, den: {case: linear_ff},
           match: [perturbation], value: max_e_q, op: "<=", threshold: 0.5}
  - id: 15f
    text: "Judged against a linear law of the same gain on the same perturbed plant: for every E in [0, 1] Method 2 is within 10 % of the matched-gain linear law (K_i + g_i S_i, + the same ff) on every joint. Measured (full mode): 0.93-1.28 with the encoder, 0.913-0.942 with ideal sensing."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: ratio, num: {case: hier2, perturbation: [S0, S1, S2, S3]}, den: {case: matched}, match: [perturbation],
           value: max_e_q, op: within, threshold: 0.1}
  - id: 15g
    text: "Judged against a linear law of the same gain on the same perturbed plant: for every E in [0, 1] the matched-gain linear law tracks better than Method 1 on every joint (Method 1's robust term is held for T_c = 0.01 s). Measured (full mode): Method 1's error is 6.4-7.2 x the matched law's with the encoder (6.5-8.9 with ideal sensing)."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, num: {case: hier1, perturbation: [S0, S1, S2, S3]}, den: {case: matched}, match: [perturbation],
           value: max_e_q, op: ">", threshold: 1.0}
