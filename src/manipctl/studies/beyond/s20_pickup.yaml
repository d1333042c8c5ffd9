# Study 20 (beyond the thesis): the thesis's "expected variation" -- the arm picks up a load during the move.
id: 20
name: pickup
title: Payload pick-up during the move
summary: >
  Every law the reproduction ranks (study 17: the linear baseline, linear + ff, the matched-gain linear law
  + ff, local, global, centralized, hierarchical M1 and M2, all robust laws with the documented options and
  the feed-forward) on puma3, 1 ms controller, 40 V drive supply, designed once for 0-20 kg. The arm starts
  the default 2 s move empty (0 kg) and picks up 2.5 kg (its rated payload), 10 kg or 20 kg at t = 1.0 s,
  mid-move; no law is told. Each run reports, per joint, the peak error after the change
  (max_e_q_after_change: max |e_q,i| over t >= 1.0 s) and the recovery time (recovery_time: from t = 1.0 s
  until |e_q,i| falls below 2 x the joint's largest error of the same run before the change, floor 1e-5 rad,
  and stays below it to the end of the 3 s run; inf when the run ends above it: it never recovers).
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4}
cases:  # each law starts empty (loads: [0]) and picks up 2.5, 10 or 20 kg at t = 1.0 s
  linear: {controller: linear, label: linear baseline, loads: [0],
          vary: {payload_change: [[1.0, 2.5], [1.0, 10], [1.0, 20]]}}
  linear_ff: {controller: linear, options: {feedforward: true}, label: linear + ff, loads: [0],
             vary: {payload_change: [[1.0, 2.5], [1.0, 10], [1.0, 20]]}}
  matched: {controller: matched-linear, preset: documented, options: {feedforward: true}, label: "matched-gain linear (K_i + g_i S_i) + ff", loads: [0],
           vary: {payload_change: [[1.0, 2.5], [1.0, 10], [1.0, 20]]}}
  local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff, loads: [0],
         vary: {payload_change: [[1.0, 2.5], [1.0, 10], [1.0, 20]]}}
  global: {controller: global, preset: documented, options: {feedforward: true}, label: global + ff, loads: [0],
          vary: {payload_change: [[1.0, 2.5], [1.0, 10], [1.0, 20]]}}
  central: {controller: centralized, preset: documented, options: {feedforward: true}, label: centralized + ff, loads: [0],
           vary: {payload_change: [[1.0, 2.5], [1.0, 10], [1.0, 20]]}}
  hier1: {controller: hier1, preset: documented, options: {feedforward: true}, label: hierarchical M1 + ff, loads: [0],
         vary: {payload_change: [[1.0, 2.5], [1.0, 10], [1.0, 20]]}}
  hier2: {controller: hier2, preset: documented, options: {feedforward: true}, label: hierarchical M2 + ff, loads: [0],
         vary: {payload_change: [[1.0, 2.5], [1.0, 10], [1.0, 20]]}}
tables:
  - name: pickup
    title: "Pick-up at t = 1.0 s (0 kg before): peak position error after the change (rad) and recovery time (s), per joint"
    rows: payload_change
    columns:
      - {label: linear baseline, select: {case: linear}, values: [max_e_q_after_change, recovery_time]}
      - {label: linear + ff, select: {case: linear_ff}, values: [max_e_q_after_change, recovery_time]}
      - {label: matched-gain linear + ff, select: {case: matched}, values: [max_e_q_after_change, recovery_time]}
      - {label: local + ff, select: {case: local}, values: [max_e_q_after_change, recovery_time]}
      - {label: global + ff, select: {case: global}, values: [max_e_q_after_change, recovery_time]}
      - {label: centralized + ff, select: {case: central}, values: [max_e_q_after_change, recovery_time]}
      - {label: hierarchical M1 + ff, select: {case: hier1}, values: [max_e_q_after_change, recovery_time]}
      - {label: hierarchical M2 + ff, select: {case: hier2}, values: [max_e_q_after_change, recovery_time]}
figures:
  - {file: fig20_01_pickup_error_shoulder_20kg, kind: timeseries, variable: e_q,
     select: {case: [linear_ff, matched, local, global, central, hier1, hier2], payload_change: [[1.0, 20]]},
     joints: [shoulder],
     caption: "Shoulder position error of every law + ff when the arm picks up 20 kg at t = 1.0 s (the linear baseline without ff, far larger, is in the table)."}
  - {file: fig20_02_pickup_error_elbow_20kg, kind: timeseries, variable: e_q,
     select: {case: [linear_ff, matched, local, global, central, hier1, hier2], payload_change: [[1.0, 20]]},
     joints: [elbow], caption: "The same for the elbow."}
  - {file: fig20_03_pickup_peak_after_change_20kg, kind: bar, metrics: [max_e_q_after_change],
     select: {case: [linear, linear_ff, matched, local, global, central, hier1, hier2], payload_change: [[1.0, 20]]},
     log_y: true, caption: "Peak position error after picking up 20 kg at t = 1.0 s, per joint and law (log scale)."}
claims:
  - id: 20a
    text: "No law loses the arm: every run ends 'ok' at every load picked up."
    source: manipctl behaviour target
    expect: holds
    rule: {type: status, select: {case: [linear, linear_ff, matched, local, global, central, hier1, hier2]}}
  - id: 20b
    text: "After picking up 20 kg the local law's (+ ff) peak error is below the linear baseline's on every joint."
    source: "manipctl behaviour target (thesis [S-abs]: the robust law is insensitive to the load)"
    expect: holds
    rule: {type: ratio, num: {case: local, payload_change: [[1.0, 20]]}, den: {case: linear, payload_change: [[1.0, 20]]},
           value: max_e_q_after_change, op: "<", threshold: 1.0}
  - id: 20c
    text: "Every law recovers within 0.5 s of picking up its rated payload (2.5 kg) on every joint."
    source: manipctl behaviour target (a prediction; the tolerance is 2 x the run's own error before the change)
    expect: none
    rule: {type: bound, select: {case: [linear, linear_ff, matched, local, global, central, hier1, hier2],
                                 payload_change: [[1.0, 2.5]]},
           value: recovery_time, op: "<=", threshold: 0.5}
  - id: 20d
    text: "Every robust law (+ ff) recovers within 1 s of picking up 20 kg on every joint."
    source: manipctl behaviour target (a prediction)
    expect: none
    rule: {type: bound, select: {case: [local, global, central, hier1, hier2], payload_change: [[1.0, 20]]},
           value: recovery_time, op: "<=", threshold: 1.0}
  - id: 20e
    text: "Judged against a linear law of the same gain: after picking up 20 kg the local and global laws' (+ ff) peak error equals the matched-gain linear law's (+ the same ff) within 1 % on every joint (as 4f and 17f find at a constant load)."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, num: {case: [local, global], payload_change: [[1.0, 20]]},
           den: {case: matched, payload_change: [[1.0, 20]]}, value: max_e_q_after_change, op: within, threshold: 0.01}
  - id: 20f
    text: "The peak error after the change grows with the load picked up (2.5 < 10 < 20 kg) for the linear baseline on every joint."
    source: manipctl behaviour target (a prediction)
    expect: none
    rule: {type: monotone, select: {case: linear}, over: payload_change, value: max_e_q_after_change, direction: increasing}
