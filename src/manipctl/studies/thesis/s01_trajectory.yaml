# Case study 1 of docs/methods.md §9.2: the desired motion every other study tracks.
id: 1
name: trajectory
title: The desired motion (cycloidal move)
thesis: {section: "4.5.1", figures: "4.2-4.4"}
summary: >
  The thesis move of docs/methods.md §8: a rest-to-rest cycloidal profile from the L-pose q0 = (0, 0, 0) rad by
  Delta = (1.0, 0.8, -0.8) rad in tau = 2 s, then held to t = 3 s. The third-order controllers need the
  desired position, velocity and acceleration, and the jerk enters their feed-forward terms.
robot: puma3
horizon: 3.0
cases:
  move: {kind: trajectory, label: thesis move}
figures:
  - {file: fig4_02_desired_position, thesis: "4.2", kind: trajectory, variable: q_d, select: {case: move}}
  - {file: fig4_03_desired_velocity, thesis: "4.3", kind: trajectory, variable: qd_d, select: {case: move}}
  - {file: fig4_04_desired_acceleration, thesis: "4.4", kind: trajectory, variable: qdd_d, select: {case: move}}
claims:
  - id: 1a
    text: "The move is smooth: desired position, velocity and acceleration are continuous."
    source: thesis [R]; docs/methods.md §8
    expect: holds
    note: >
      continuity_x = max |x(t+h) - x(t)| / (h max |dx/dt|) on a 0.1 ms grid is at most 1 for a continuous x
      (mean-value theorem) and of order 1/h across a jump.
    rule: {type: bound, select: {case: move}, value: [continuity_q, continuity_qd, continuity_qdd], op: "<=",
           threshold: 1.001}
  - id: 1b
    text: "Peaks and end point follow the closed forms: |qd| peaks at 2 Delta/tau, |qdd| at 2 pi Delta/tau^2, and the arm travels Delta."
    source: docs/methods.md §8
    expect: holds
    rule:
      type: reference
      tolerance: 1.0e-3
      references:
        - {select: {case: move}, value: peak_qd, values: [1.0, 0.8, 0.8]}
        - {select: {case: move}, value: peak_qdd, values: [1.5707963, 1.2566371, 1.2566371]}
        - {select: {case: move}, value: travel, values: [1.0, 0.8, 0.8]}
  - id: 1c
    text: The arm is at rest at the end of the horizon (desired velocity and acceleration zero).
    source: docs/methods.md §8
    expect: holds
    rule: {type: bound, select: {case: move}, value: [final_qd, final_qdd], op: "<=", threshold: 1.0e-12}
notes:
  - "The desired jerk jumps at t = 0 and t = tau (4 pi^2 Delta / tau^3 = 4.93 rad/s^3 on the waist): the
    feed-forward of the third-order laws steps there (the design reports it as a TrajectoryWarning). A septic
    profile (trajectory: {profile: septic, ...}) would make it continuous."
  - Peaks qd <= 1 rad/s and qdd <= 1.57 rad/s^2 lie inside the PUMA's joint-speed limits (about 1.5-3 rad/s, docs/methods.md §8).
