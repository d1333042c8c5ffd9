# Case study 17 of docs/methods.md §9.2: all methods side by side.
id: 17
name: ranking
title: All methods compared (ranking)
thesis: {section: "6.5.6", figures: "6.49-6.51"}
summary: >
  Local, global, hierarchical M1 and M2 and centralized (all with the §13.3 options and the feed-forward;
  T_c = 0.01 s) on puma3 at 10 and 20 kg, and on the heavy-drive puma3-hd at 0 and 2.5 kg, where every design
  has a certificate, so the simulated error can be checked against the certified radius eta. The puma3
  laws also run at 0, 2.5, 5 and 15 kg (the sweep_ cases, same designs, same labels), so the summary figure of
  the report shows every law and baseline over the whole payload range 0-20 kg. Two model-based baselines
  join them on puma3 (docs/methods.md §9.3): PD plus gravity compensation and computed torque on the nominal
  model (10 kg, the middle of the design range), error poles at the linear baseline's bandwidth (-20, double).
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {loads: [0, 2.5, 5, 10, 15, 20], step: 2.0e-4, horizon: 2.5}
cases:
  local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff, loads: [10, 20]}
  global: {controller: global, preset: documented, options: {feedforward: true}, label: global + ff, loads: [10, 20]}
  hier1: {controller: hier1, preset: documented, options: {feedforward: true}, label: hierarchical M1 + ff, loads: [10, 20]}
  hier2: {controller: hier2, preset: documented, options: {feedforward: true}, label: hierarchical M2 + ff, loads: [10, 20]}
  central: {controller: centralized, preset: documented, options: {feedforward: true}, label: centralized + ff,
            loads: [10, 20]}
  linear: {controller: linear, label: linear baseline, loads: [10, 20]}
  matched: {controller: matched-linear, preset: documented, options: {feedforward: true},
            label: "matched-gain linear (K_i + g_i S_i) + ff", loads: [10, 20]}
  pdg: {controller: pd-gravity, label: PD + gravity compensation, loads: [10, 20]}
  ct: {controller: computed-torque, label: computed torque (nominal 10 kg), loads: [10, 20]}
  sweep_local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff,
                loads: [0, 2.5, 5, 15]}
  sweep_global: {controller: global, preset: documented, options: {feedforward: true}, label: global + ff,
                 loads: [0, 2.5, 5, 15]}
  sweep_hier1: {controller: hier1, preset: documented, options: {feedforward: true}, label: hierarchical M1 + ff,
                loads: [0, 2.5, 5, 15]}
  sweep_hier2: {controller: hier2, preset: documented, options: {feedforward: true}, label: hierarchical M2 + ff,
                loads: [0, 2.5, 5, 15]}
  sweep_central: {controller: centralized, preset: documented, options: {feedforward: true}, label: centralized + ff,
                  loads: [0, 2.5, 5, 15]}
  sweep_linear: {controller: linear, label: linear baseline, loads: [0, 2.5, 5, 15]}
  sweep_matched: {controller: matched-linear, preset: documented, options: {feedforward: true},
                  label: "matched-gain linear (K_i + g_i S_i) + ff", loads: [0, 2.5, 5, 15]}
  sweep_pdg: {controller: pd-gravity, label: PD + gravity compensation, loads: [0, 2.5, 5, 15]}
  sweep_ct: {controller: computed-torque, label: computed torque (nominal 10 kg), loads: [0, 2.5, 5, 15]}
  hd_local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff, robot: puma3-hd,
             payload_range: [0, 2.5], loads: [0, 2.5]}
  hd_global: {controller: global, preset: documented, options: {feedforward: true}, label: global + ff, robot: puma3-hd,
              payload_range: [0, 2.5], loads: [0, 2.5]}
  hd_hier1: {controller: hier1, preset: documented, options: {feedforward: true}, label: hierarchical M1 + ff,
             robot: puma3-hd, payload_range: [0, 2.5], loads: [0, 2.5]}
  hd_hier2: {controller: hier2, preset: documented, options: {feedforward: true}, label: hierarchical M2 + ff,
             robot: puma3-hd, payload_range: [0, 2.5], loads: [0, 2.5]}
  hd_central: {controller: centralized, preset: documented, options: {feedforward: true}, label: centralized + ff,
               robot: puma3-hd, payload_range: [0, 2.5], loads: [0, 2.5]}
  hd_linear: {controller: linear, label: linear baseline, robot: puma3-hd, payload_range: [0, 2.5], loads: [0, 2.5]}
  hd_matched: {controller: matched-linear, preset: documented, options: {feedforward: true},
               label: "matched-gain linear (K_i + g_i S_i) + ff", robot: puma3-hd, payload_range: [0, 2.5], loads: [0, 2.5]}
tables:
  - name: ranking
    title: "Ranking of the methods: worst-joint max position error"
    rows: case_label
    columns:
      - {label: "puma3, 20 kg", select: {case: [local, global, hier1, hier2, central, matched, linear, pdg, ct], payload: 20},
         values: [max_e_q]}
      - {label: "puma3-hd, 2.5 kg", select: {case: [hd_local, hd_global, hd_hier1, hd_hier2, hd_central, hd_matched, hd_linear],
                                             payload: 2.5}, values: [max_e_q, cert.eta]}
figures:
  - {file: fig6_49_methods_error_joint1_20kg, thesis: "6.49", kind: timeseries, variable: e_q,
     select: {case: [local, global, hier1, hier2, central], payload: 20}, joints: [waist]}
  - {file: fig6_50_methods_error_joint2_20kg, thesis: "6.50", kind: timeseries, variable: e_q,
     select: {case: [local, global, hier1, hier2, central], payload: 20}, joints: [shoulder]}
  - {file: fig6_51_methods_error_joint3_20kg, thesis: "6.51", kind: timeseries, variable: e_q,
     select: {case: [local, global, hier1, hier2, central], payload: 20}, joints: [elbow]}
  - {file: fig6_51b_methods_max_error_puma3_20kg, kind: bar, metrics: [max_e_q],
     select: {case: [linear, local, global, hier1, hier2, central], payload: 20}, log_y: true,
     caption: "Max position error per joint of every method, puma3 at 20 kg (log scale)."}
  - {file: fig6_51c_methods_max_error_puma3hd, kind: bar, metrics: [max_e_q],
     select: {case: [hd_linear, hd_local, hd_global, hd_hier1, hd_hier2, hd_central], payload: 2.5}, log_y: true,
     caption: "The same on puma3-hd at 2.5 kg, where every robust design is certified."}
claims:
  - id: 17a
    text: Method 2 tracks better than method 1 (smaller max error on every joint and load).
    source: thesis [R]
    expect: none
    rule: {type: ratio, pairs: [[hier2, hier1], [hd_hier2, hd_hier1]], value: max_e_q, op: "<", threshold: 1.0}
  - id: 17b
    text: Every robust method beats the linear baseline by at least a factor 2 on every joint (puma3 and puma3-hd).
    source: thesis [S-abs]; threshold [C]
    expect: none
    rule: {type: ratio, pairs: [[local, linear], [global, linear], [hier1, linear], [hier2, linear], [central, linear],
                                [hd_local, hd_linear], [hd_global, hd_linear], [hd_hier1, hd_linear],
                                [hd_hier2, hd_linear], [hd_central, hd_linear]],
           value: max_e_q, op: "<=", threshold: 0.5}
  - id: 17c
    text: On puma3-hd every robust design is certified (its sufficient condition holds).
    source: reference values of an independent prototype (docs/methods.md §13.5)
    expect: holds
    rule: {type: certificate, select: {case: [hd_local, hd_global, hd_hier1, hd_hier2, hd_central]},
           require: [{field: holds, op: "==", value: true}]}
  - id: 17d
    text: On puma3-hd the simulated max error stays inside the certified ball eta of each design.
    source: manipctl behaviour target
    expect: holds
    rule: {type: inside_eta, select: {case: [hd_local, hd_global, hd_hier1, hd_hier2, hd_central]}}
  - id: 17e
    text: The decentralized laws (local, global) stay within 3 x the centralized law's error on puma3-hd too.
    source: manipctl behaviour target (on puma3)
    expect: none
    rule: {type: ratio, pairs: [[hd_local, hd_central], [hd_global, hd_central]], value: max_e_q, op: "<=",
           threshold: 3.0}
  - id: 17f
    text: "Judged against a linear law of the same gain: the local and global laws (+ ff) equal the matched-gain linear law (K_i + g_i S_i, + the same ff) within 1 % on every joint, on puma3 and puma3-hd."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: none  # with the encoder: no stated expectation (the target was set with ideal sensing)
    ideal: holds
    rule: {type: ratio, pairs: [[local, matched], [global, matched], [hd_local, hd_matched], [hd_global, hd_matched]],
           value: max_e_q, op: within, threshold: 0.01}
  - id: 17g
    text: "17b judged against the matched-gain linear law (+ ff) instead of the low-gain baseline: no robust method beats it by a factor 2 on any joint (puma3 and puma3-hd). Measured (full mode, ratio to it, puma3 and puma3-hd): with the encoder local 1.00-5.8, global 1.00-6.4, hier2 0.93-10.9, hier1 3.1-18, centralized 1.4-71; with ideal sensing local and global 1.00, hier2 0.91-0.94 on puma3 (0.91-2.85 on puma3-hd), hier1 6.6-7.7, centralized 8-90 on puma3 (0.77-4.1 on puma3-hd)."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, pairs: [[local, matched], [global, matched], [hier1, matched], [hier2, matched], [central, matched],
                                [hd_local, hd_matched], [hd_global, hd_matched], [hd_hier1, hd_matched],
                                [hd_hier2, hd_matched], [hd_central, hd_matched]],
           value: max_e_q, op: ">=", threshold: 0.5}
  - id: 17h
    text: "Judged against computed torque at the linear baseline's bandwidth (nominal model at 10 kg): away from its nominal payload (0, 2.5, 5, 15 and 20 kg) the local law (+ ff) is at least 10 x better on every joint. Measured (full mode, the encoder): local / computed torque 0.0027-0.045, the largest on the shoulder at 15 kg (computed torque 9-18 mrad on the shoulder from 5-10 kg of payload mismatch). At its nominal 10 kg computed torque tracks to 0.07 / 0.14 / 0.22 mrad: 2.2 x better than the local law on the shoulder, 3.4 x and 2.1 x worse on the waist and elbow (ideal sensing: 0.0015-0.044; 2.1 x better, 4.4 x and 2.2 x worse)."
    source: manipctl measurement (docs/methods.md §9.3)
    expect: holds
    rule: {type: ratio, num: {case: [local, sweep_local], payload: [0, 2.5, 5, 15, 20]},
           den: {case: [ct, sweep_ct], payload: [0, 2.5, 5, 15, 20]}, match: [payload],
           value: max_e_q, op: "<=", threshold: 0.1}
  - id: 17i
    text: "PD plus gravity compensation is no remedy for the low-gain baseline: it does not beat the linear baseline by a factor 2 on any joint at any load (its error is the dynamic lag of a 20 1/s loop without feed-forward). Measured (full mode): pd-gravity / linear 0.79-0.83 on the shoulder, 1.00 on the waist, 1.02-1.04 on the elbow."
    source: manipctl measurement (docs/methods.md §9.3)
    expect: holds
    rule: {type: ratio, pairs: [[pdg, linear], [sweep_pdg, sweep_linear]], value: max_e_q, op: ">=", threshold: 0.5}
