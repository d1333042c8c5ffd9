# Study 19 (beyond the thesis): how slow may the digital controller be?
id: 19
name: sampling
title: Sampling limits of the digital controllers (control period, computation delay, measurement delay)
summary: >
  The thesis's laws run as digital controllers. Here the control period T is swept from 0.1 to 5 ms, with and
  without a one-sample computation delay, for the documented local law, its matched-gain linear law, the linear
  baseline and Method 2, all with the decentralized feed-forward, at 10 kg. Each design is made for the period
  it runs at (the sampling-aware layer gain g_i = 1 / (T (P_i B_i)_3 b_i,max) falls as T grows). Then, at
  T = 1 ms, the sensors' measurement delay is swept from 0 to 5 ms (the plant state the controller reads is that
  old; exact, a whole number of RK4 steps), with ideal sensing and with the encoder and its default observer.
  The claims say where each law stops tracking to 1 mrad, where it starts to chatter against the 40 V supply
  and where it loses the arm.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40}
quick: {horizon: 3.0}  # the delayed 5 ms loop's oscillation builds up after the move (2 s) and shows by 3 s
cases:
  local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff, loads: [10],
          vary: {control_period_s: [1.0e-4, 1.0e-3, 2.0e-3, 5.0e-3]}}
  matched: {controller: matched-linear, preset: documented, options: {feedforward: true},
            label: "matched-gain linear + ff", loads: [10], vary: {control_period_s: [1.0e-4, 1.0e-3, 2.0e-3, 5.0e-3]}}
  linear: {controller: linear, options: {feedforward: true}, label: linear + ff, loads: [10],
           vary: {control_period_s: [1.0e-4, 1.0e-3, 2.0e-3, 5.0e-3]}}
  hier2: {controller: hier2, preset: documented, options: {feedforward: true}, label: hierarchical M2 + ff,
          loads: [10], vary: {control_period_s: [1.0e-4, 1.0e-3, 2.0e-3, 5.0e-3]}}
  local_delay: {controller: local, preset: documented, options: {feedforward: true}, label: "local + ff, delay",
                loads: [10], scenario: {delay: true}, vary: {control_period_s: [1.0e-4, 1.0e-3, 2.0e-3, 5.0e-3]}}
  linear_delay: {controller: linear, options: {feedforward: true}, label: "linear + ff, delay", loads: [10],
                 scenario: {delay: true}, vary: {control_period_s: [1.0e-4, 1.0e-3, 2.0e-3, 5.0e-3]}}
  local_md: {controller: local, preset: documented, options: {feedforward: true},
             label: "local + ff, measurement delay", loads: [10],
             vary: {measurement_delay: [0.0, 2.0e-4, 5.0e-4, 1.0e-3, 2.0e-3, 5.0e-3]}}
  matched_md: {controller: matched-linear, preset: documented, options: {feedforward: true},
               label: "matched-gain linear + ff, measurement delay", loads: [10],
               vary: {measurement_delay: [0.0, 2.0e-4, 5.0e-4, 1.0e-3, 2.0e-3, 5.0e-3]}}
  linear_md: {controller: linear, options: {feedforward: true}, label: "linear + ff, measurement delay", loads: [10],
              vary: {measurement_delay: [0.0, 2.0e-4, 5.0e-4, 1.0e-3, 2.0e-3, 5.0e-3]}}
  hier2_md: {controller: hier2, preset: documented, options: {feedforward: true},
             label: "hierarchical M2 + ff, measurement delay", loads: [10],
             vary: {measurement_delay: [0.0, 2.0e-4, 5.0e-4, 1.0e-3, 2.0e-3, 5.0e-3]}}
  local_enc: {controller: local, preset: documented, options: {feedforward: true},
              label: "local + ff, encoder + observer, measurement delay", loads: [10], scenario: {sensing: encoder},
              vary: {measurement_delay: [0.0, 5.0e-4, 1.0e-3, 2.0e-3]}}
  linear_enc: {controller: linear, options: {feedforward: true},
               label: "linear + ff, encoder + observer, measurement delay", loads: [10], scenario: {sensing: encoder},
               vary: {measurement_delay: [0.0, 5.0e-4, 1.0e-3, 2.0e-3]}}
tables:
  - name: sampling
    title: "Worst-joint max position error (rad) against the control period T (s), 10 kg"
    rows: control_period_s
    columns:
      - {label: local + ff, select: {case: local}, values: [max_e_q]}
      - {label: matched-gain linear + ff, select: {case: matched}, values: [max_e_q]}
      - {label: linear + ff, select: {case: linear}, values: [max_e_q]}
      - {label: hierarchical M2 + ff, select: {case: hier2}, values: [max_e_q]}
      - {label: "local + ff, delay", select: {case: local_delay}, values: [max_e_q]}
      - {label: "linear + ff, delay", select: {case: linear_delay}, values: [max_e_q]}
  - name: measurement_delay
    title: "Measurement delay (s) at T = 1 ms, 10 kg: worst-joint max position error (rad) and the largest fraction of samples at the 40 V supply"
    rows: measurement_delay
    columns:
      - {label: local + ff, select: {case: local_md}, values: [max_e_q, frac_saturated]}
      - {label: matched-gain linear + ff, select: {case: matched_md}, values: [max_e_q, frac_saturated]}
      - {label: linear + ff, select: {case: linear_md}, values: [max_e_q, frac_saturated]}
      - {label: hierarchical M2 + ff, select: {case: hier2_md}, values: [max_e_q, frac_saturated]}
      - {label: "local + ff, encoder", select: {case: local_enc}, values: [max_e_q, frac_saturated]}
      - {label: "linear + ff, encoder", select: {case: linear_enc}, values: [max_e_q, frac_saturated]}
claims:
  - id: 19a
    text: "No law loses the arm anywhere in the sweep: every run from T = 0.1 to 5 ms ends 'ok', with and without the one-sample delay."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: status, select: {case: [local, matched, linear, hier2, local_delay, linear_delay]}}
  - id: 19b
    text: "The local law (+ ff) tracks to 1 mrad on every joint up to T = 2 ms (its error grows about linearly with T: the layer gain g_i falls as 1/T)."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: bound, select: {case: local, control_period_s: [1.0e-4, 1.0e-3, 2.0e-3]}, value: max_e_q, op: "<=",
           threshold: 1.0e-3}
  - id: 19c
    text: "At T = 5 ms the local law no longer tracks to 1 mrad (on at least one joint)."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: bound, select: {case: local, control_period_s: 5.0e-3}, value: max_e_q, op: ">", threshold: 1.0e-3,
           quantifier: any}
  - id: 19d
    text: "At every period the local law equals its matched-gain linear law within 1 % on every joint: the robust term adds nothing measurable at any T."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, pairs: [[local, matched]], value: max_e_q, op: within, threshold: 0.01}
  - id: 19e
    text: "With the one-sample delay the local law's high gain costs it: at T = 5 ms the loop does not settle after the move but oscillates against the 40 V supply, and its error is more than twice the error without the delay on every joint (in an 8 s run the oscillation persists at rest with 5.7 mrad; it does not diverge)."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: ratio, num: {case: local_delay, control_period_s: 5.0e-3}, den: {case: local, control_period_s: 5.0e-3},
           value: max_e_q, op: ">=", threshold: 2.0}
  - id: 19f
    text: "The low-gain linear law hardly notices the period: its error at T = 5 ms is within 10 % of that at 0.1 ms on every joint (no delay)."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: ratio, num: {case: linear, control_period_s: 5.0e-3}, den: {case: linear, control_period_s: 1.0e-4},
           value: max_e_q, op: within, threshold: 0.1}
  - id: 19g
    text: "No law loses the arm with a measurement delay up to 5 ms: every run ends 'ok' (ideal sensing and encoder + observer); a high-gain law that the delay destabilises is held in a limit cycle by the 40 V supply (19i) rather than diverging."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: status, select: {case: [local_md, matched_md, linear_md, hier2_md, local_enc, linear_enc]}}
  - id: 19h
    text: "With ideal sensing the local law (+ ff) absorbs a measurement delay up to 1 ms: its error stays within 1.1 mrad on every joint (about 1 mrad per ms of delay)."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: bound, select: {case: local_md, measurement_delay: [0.0, 2.0e-4, 5.0e-4, 1.0e-3]},
           value: max_e_q, op: "<=", threshold: 1.1e-3}
  - id: 19m
    text: "Up to a 1 ms measurement delay no sample of the local law (+ ff) reaches the 40 V supply (ideal sensing)."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: bound, select: {case: local_md, measurement_delay: [0.0, 2.0e-4, 5.0e-4, 1.0e-3]},
           value: frac_saturated, op: "<=", threshold: 0.0}
  - id: 19i
    text: "From a 2 ms measurement delay the high-gain laws (local, matched-gain linear, Method 2) chatter against the 40 V supply: more than 10 % of the samples saturated on some joint (the loop of gain K_i + g_i S_i, poles near -900 1/s, does not tolerate the lag)."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: bound, select: {case: [local_md, matched_md, hier2_md], measurement_delay: [2.0e-3, 5.0e-3]},
           value: frac_saturated, op: ">", threshold: 0.1, quantifier: any}
  - id: 19j
    text: "The low-gain linear law (+ ff) never reaches the supply with a measurement delay up to 5 ms (ideal sensing and encoder)."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: bound, select: {case: [linear_md, linear_enc]}, value: frac_saturated, op: "<=", threshold: 0.0}
  - id: 19n
    text: "Its worst joint, the gravity-loaded shoulder, does not notice a 5 ms measurement delay: error within 10 % of that without delay (the waist's small error grows about 1 mrad per ms of delay, as the high-gain laws' do)."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: ratio, num: {case: linear_md, measurement_delay: 5.0e-3}, den: {case: linear_md, measurement_delay: 0.0},
           value: max_e_q, joints: [shoulder], op: within, threshold: 0.1}
  - id: 19k
    text: "At every measurement delay the local law equals its matched-gain linear law within 1 % on every joint: the robust term adds nothing against the delay either."
    source: manipctl behaviour target (the matched-gain comparison)
    expect: holds
    rule: {type: ratio, pairs: [[local_md, matched_md]], value: max_e_q, op: within, threshold: 0.01}
  - id: 19l
    text: "With the encoder and its observer the margin shrinks: at a 1 ms measurement delay the local law already chatters against the supply on some joint (the observer's own lag adds to the delay)."
    source: manipctl behaviour target (measured in this study)
    expect: holds
    rule: {type: bound, select: {case: local_enc, measurement_delay: 1.0e-3}, value: frac_saturated, op: ">",
           threshold: 0.1, quantifier: any}
