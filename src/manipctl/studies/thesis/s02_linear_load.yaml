# Case study 2 of docs/methods.md §9.2: the independent-joint linear baseline under payload change.
id: 2
name: linear_load
title: Linear baseline under payload change
thesis: {section: "4.5.2", figures: "4.5-4.6"}
summary: >
  The independent-joint linear state feedback u_i = -K_i x~_i (poles -20, -150, -250 on each nominal
  decoupled subsystem; no robust term, no feed-forward) tracks the thesis move at 0, 2.5 (the PUMA's rated
  payload), 10 and 20 kg. It is the yardstick of every robust law. docs/methods.md §13.1 gives the numbers an
  independent prototype measured.
robot: puma3
payload_range: [0, 20]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40, sensing: encoder}  # realistic sensing (docs/reproduce.md, "Realistic sensing")
quick: {step: 2.0e-4}   # every load: the §13.1 reference check needs 10 kg too
cases:
  linear: {controller: linear, label: linear baseline, loads: [0, 2.5, 10, 20]}
figures:
  - {file: fig4_05_linear_error_0kg, thesis: "4.5", kind: timeseries, variable: e_q,
     select: {case: linear, payload: 0}}
  - {file: fig4_06_linear_error_20kg, thesis: "4.6", kind: timeseries, variable: e_q,
     select: {case: linear, payload: 20}}
  - {file: fig4_06b_linear_error_loads, kind: timeseries, variable: e_q, select: {case: linear},
     caption: "All loads overlaid: the shoulder error grows with the payload, waist and elbow barely change."}
claims:
  - id: 2a
    text: The linear baseline reproduces the reference values of an independent prototype (docs/methods.md §13.1) within 5 % (max position errors and the final shoulder error).
    source: manipctl behaviour target; reference values of an independent prototype (docs/methods.md §13.1)
    expect: holds
    rule:
      type: reference
      tolerance: 0.05
      references:
        - {select: {case: linear, payload: 0}, value: max_e_q, values: [0.0127, 0.0289, 0.0308]}
        - {select: {case: linear, payload: 10}, value: max_e_q, values: [0.0126, 0.0329, 0.0288]}
        - {select: {case: linear, payload: 20}, value: max_e_q, values: [0.0125, 0.0369, 0.0265]}
        - {select: {case: linear, payload: 0}, value: final_e_q, abs: true, joints: [shoulder], values: [0.00185]}
        - {select: {case: linear, payload: 10}, value: final_e_q, abs: true, joints: [shoulder], values: [0.00458]}
        - {select: {case: linear, payload: 20}, value: final_e_q, abs: true, joints: [shoulder], values: [0.00736]}
  - id: 2b
    text: The linear baseline's error grows with the payload (shoulder, the joint gravity loads).
    source: manipctl behaviour target; thesis [R]
    expect: holds
    rule: {type: monotone, select: {case: linear}, over: payload, direction: increasing, value: max_e_q,
           joints: [shoulder]}
  - id: 2c
    text: The gravity-induced steady-state error grows with the payload (final shoulder error, t = 3 s).
    source: docs/methods.md §9.1 [N]
    expect: holds
    rule: {type: monotone, select: {case: linear}, over: payload, direction: increasing, value: final_e_q,
           abs: true, joints: [shoulder]}
  - id: 2d
    text: "It grows markedly: the final shoulder error at 20 kg is at least twice that at 0 kg."
    source: thesis [R] ("error grows markedly with load")
    expect: none
    rule: {type: ratio, num: {case: linear, payload: 20}, den: {case: linear, payload: 0}, value: final_e_q,
           abs: true, joints: [shoulder], op: ">=", threshold: 2.0}
notes:
  - The waist and elbow errors fall slightly with the load (the payload changes the inertia coupling, not their
    gravity torque); only the shoulder carries the payload's weight.
