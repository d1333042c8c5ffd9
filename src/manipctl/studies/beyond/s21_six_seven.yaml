# Study 21 (beyond the thesis): the laws on six- and seven-joint arms.
id: 21
name: six_seven
title: "Beyond the thesis: six and seven joints (puma560, ur5, panda)"
summary: >
  The documented local, global and Method 2 (hier2) laws, with the decentralized feed-forward, against the
  low-gain linear baseline and the matched-gain linear law (K_i + g_i S_i, + the same feed-forward) on the
  six-joint PUMA 560 (puma560, 0-20 kg, 40 V), the six-joint Universal Robots UR5 (ur5, 0-5 kg, 48 V) and the
  seven-joint Franka Emika Panda (panda, 0-3 kg, 48 V). The ur5 and panda kinematics and inertials are their
  URDFs'; their drives (gear ratios, motor constants) are assumed in the robot files, consistent with the
  published joint torques, speeds and supplies. Each arm follows its default move (a 2 s cycloidal move of
  0.5 rad on every joint, from 0 or, where the joint limits leave no room, from mid-range: panda's joints 4
  and 6), each law is designed once for the arm's whole payload range with
  sampled bounds, and runs with the 1 ms controller at 0 kg, intermediate loads and the rated payload. Every
  design reports the thesis's certificate (W_L, W_G, W_H2); the claims record what was measured, the rules
  decide them, and none states an expectation.
robot: puma560
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
# quick: 0 kg and each arm's largest payload (20 kg on puma560, 5 kg on ur5, 3 kg on panda), 0.2 ms RK4 step
quick: {loads: [0, 3, 5, 20], step: 2.0e-4, horizon: 2.5}
cases:
  puma560_linear: {controller: linear, label: linear baseline, loads: [0, 2.5, 10, 20]}
  puma560_matched: {controller: matched-linear, preset: documented, options: {feedforward: true},
                    label: "matched-gain linear (K_i + g_i S_i) + ff", loads: [0, 2.5, 10, 20]}
  puma560_local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff,
                  loads: [0, 2.5, 10, 20]}
  puma560_global: {controller: global, preset: documented, options: {feedforward: true}, label: global + ff,
                   loads: [0, 2.5, 10, 20]}
  puma560_hier2: {controller: hier2, preset: documented, options: {feedforward: true}, label: hierarchical M2 + ff,
                  loads: [0, 2.5, 10, 20]}
  ur5_linear: {controller: linear, label: linear baseline, robot: ur5, scenario: {voltage_limit: 48},
               loads: [0, 2.5, 5]}
  ur5_matched: {controller: matched-linear, preset: documented, options: {feedforward: true}, robot: ur5,
                label: "matched-gain linear (K_i + g_i S_i) + ff", scenario: {voltage_limit: 48}, loads: [0, 2.5, 5]}
  ur5_local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff, robot: ur5,
              scenario: {voltage_limit: 48}, loads: [0, 2.5, 5]}
  ur5_global: {controller: global, preset: documented, options: {feedforward: true}, label: global + ff, robot: ur5,
               scenario: {voltage_limit: 48}, loads: [0, 2.5, 5]}
  ur5_hier2: {controller: hier2, preset: documented, options: {feedforward: true}, label: hierarchical M2 + ff,
              robot: ur5, scenario: {voltage_limit: 48}, loads: [0, 2.5, 5]}
  panda_linear: {controller: linear, label: linear baseline, robot: panda, scenario: {voltage_limit: 48},
                 loads: [0, 1.5, 3]}
  panda_matched: {controller: matched-linear, preset: documented, options: {feedforward: true}, robot: panda,
                  label: "matched-gain linear (K_i + g_i S_i) + ff", scenario: {voltage_limit: 48}, loads: [0, 1.5, 3]}
  panda_local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff,
                robot: panda, scenario: {voltage_limit: 48}, loads: [0, 1.5, 3]}
  panda_global: {controller: global, preset: documented, options: {feedforward: true}, label: global + ff,
                 robot: panda, scenario: {voltage_limit: 48}, loads: [0, 1.5, 3]}
  panda_hier2: {controller: hier2, preset: documented, options: {feedforward: true}, label: hierarchical M2 + ff,
                robot: panda, scenario: {voltage_limit: 48}, loads: [0, 1.5, 3]}
tables:
  - name: six_seven
    title: "Worst-joint max position error (rad) of every law at 0 kg and at the rated payload"
    rows: case_label
    columns:
      - {label: "puma560, 0 kg", select: {case: [puma560_linear, puma560_matched, puma560_local, puma560_global, puma560_hier2], payload: 0},
         values: [max_e_q]}
      - {label: "puma560, 20 kg", select: {case: [puma560_linear, puma560_matched, puma560_local, puma560_global, puma560_hier2], payload: 20},
         values: [max_e_q]}
      - {label: "ur5, 0 kg", select: {case: [ur5_linear, ur5_matched, ur5_local, ur5_global, ur5_hier2], payload: 0},
         values: [max_e_q]}
      - {label: "ur5, 5 kg", select: {case: [ur5_linear, ur5_matched, ur5_local, ur5_global, ur5_hier2], payload: 5},
         values: [max_e_q]}
      - {label: "panda, 0 kg", select: {case: [panda_linear, panda_matched, panda_local, panda_global, panda_hier2], payload: 0},
         values: [max_e_q]}
      - {label: "panda, 3 kg", select: {case: [panda_linear, panda_matched, panda_local, panda_global, panda_hier2], payload: 3},
         values: [max_e_q]}
  - name: six_seven_certificates
    title: "The thesis's certificate of every robust design (test matrix, its smallest eigenvalue, holds)"
    rows: case_label
    columns:
      - {label: puma560, select: {case: [puma560_local, puma560_global, puma560_hier2], payload: 0},
         values: [cert.test_matrix_min_eig, cert.holds]}
      - {label: ur5, select: {case: [ur5_local, ur5_global, ur5_hier2], payload: 0},
         values: [cert.test_matrix_min_eig, cert.holds]}
      - {label: panda, select: {case: [panda_local, panda_global, panda_hier2], payload: 0},
         values: [cert.test_matrix_min_eig, cert.holds]}
figures:
  - {file: fig21_01_ur5_error_5kg, kind: timeseries, variable: e_q,
     select: {case: [ur5_matched, ur5_local, ur5_global, ur5_hier2], payload: 5},
     caption: "ur5 at its rated 5 kg: position error of the robust laws and the matched-gain linear law (the linear baseline, far larger, is in the table)."}
  - {file: fig21_02_panda_error_3kg, kind: timeseries, variable: e_q,
     select: {case: [panda_matched, panda_local, panda_global, panda_hier2], payload: 3},
     caption: "panda at its rated 3 kg: the same."}
  # one bar figure per arm: a panel's joints are its records' joints
  - {file: fig21_03_puma560_max_error_by_joint, kind: bar, metrics: [max_e_q], log_y: true,
     select: {case: [puma560_linear, puma560_matched, puma560_local, puma560_global, puma560_hier2], payload: [0, 20]},
     title: "puma560: max position error per joint, every law, at 0 kg and 20 kg"}
  - {file: fig21_04_ur5_max_error_by_joint, kind: bar, metrics: [max_e_q], log_y: true,
     select: {case: [ur5_linear, ur5_matched, ur5_local, ur5_global, ur5_hier2], payload: [0, 5]},
     title: "ur5: max position error per joint, every law, at 0 kg and 5 kg"}
  - {file: fig21_05_panda_max_error_by_joint, kind: bar, metrics: [max_e_q], log_y: true,
     select: {case: [panda_linear, panda_matched, panda_local, panda_global, panda_hier2], payload: [0, 3]},
     title: "panda: max position error per joint, every law, at 0 kg and 3 kg"}
claims:
  - id: 21a
    text: "No law loses an arm: every run of every law ends 'ok' on puma560, ur5 and panda at every load."
    source: manipctl behaviour target (measured in this study)
    expect: none
    rule: {type: status, select: {case: [puma560_linear, puma560_matched, puma560_local, puma560_global, puma560_hier2,
                                         ur5_linear, ur5_matched, ur5_local, ur5_global, ur5_hier2, panda_linear,
                                         panda_matched, panda_local, panda_global, panda_hier2]}}
  - id: 21b
    text: "The thesis's sufficient conditions fail on all three arms: no local, global or Method 2 design is certified (W_L, W_G, W_H2 over the sampled bounds, with the input coupling)."
    source: manipctl behaviour target (measured in this study)
    expect: none
    rule: {type: certificate, select: {case: [puma560_local, puma560_global, puma560_hier2, ur5_local, ur5_global,
                                              ur5_hier2, panda_local, panda_global, panda_hier2]},
           require: [{field: holds, op: "==", value: false}]}
  - id: 21c
    text: "Every robust law (+ ff) keeps the max position error at or below 0.1 x the linear baseline's on every joint, load and arm."
    source: manipctl behaviour target (measured in this study)
    expect: none
    rule: {type: ratio, pairs: [[puma560_local, puma560_linear], [puma560_global, puma560_linear],
                                [puma560_hier2, puma560_linear], [ur5_local, ur5_linear], [ur5_global, ur5_linear],
                                [ur5_hier2, ur5_linear], [panda_local, panda_linear], [panda_global, panda_linear],
                                [panda_hier2, panda_linear]],
           value: max_e_q, op: "<=", threshold: 0.1}
  - id: 21d
    text: "Judged against a linear law of the same gain: the local law (+ ff) equals the matched-gain linear law (+ the same ff) within 1 % on every joint, load and arm (it never leaves its boundary layer, as on puma3)."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: none
    rule: {type: ratio, pairs: [[puma560_local, puma560_matched], [ur5_local, ur5_matched], [panda_local, panda_matched]],
           value: max_e_q, op: within, threshold: 0.01}
  - id: 21e
    text: "The same for the global law (+ ff)."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: none
    rule: {type: ratio, pairs: [[puma560_global, puma560_matched], [ur5_global, ur5_matched], [panda_global, panda_matched]],
           value: max_e_q, op: within, threshold: 0.01}
  - id: 21f
    text: "No robust law (+ ff) beats the matched-gain linear law (+ ff) by a factor 2 on any joint, load or arm (robust / matched >= 0.5)."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: none
    rule: {type: ratio, pairs: [[puma560_local, puma560_matched], [puma560_global, puma560_matched],
                                [puma560_hier2, puma560_matched], [ur5_local, ur5_matched], [ur5_global, ur5_matched],
                                [ur5_hier2, ur5_matched], [panda_local, panda_matched], [panda_global, panda_matched],
                                [panda_hier2, panda_matched]],
           value: max_e_q, op: ">=", threshold: 0.5}
  - id: 21g
    text: "The robust laws (+ ff) never leave their boundary layer: time outside 0 on every joint, load and arm."
    source: manipctl behaviour target (measured in this study)
    expect: none
    rule: {type: bound, select: {case: [puma560_local, puma560_global, puma560_hier2, ur5_local, ur5_global, ur5_hier2,
                                        panda_local, panda_global, panda_hier2]},
           value: time_outside, op: "<=", threshold: 0.0}
  - id: 21h
    text: "The local law (+ ff) tracks to 2 mrad on every joint at every load of every arm."
    source: manipctl behaviour target (measured in this study)
    expect: none
    rule: {type: bound, select: {case: [puma560_local, ur5_local, panda_local]}, value: max_e_q, op: "<=",
           threshold: 2.0e-3}
