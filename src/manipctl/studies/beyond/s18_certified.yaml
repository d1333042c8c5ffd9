# Study 18 (beyond the thesis): certificates that are proofs (docs/certificates.md).
id: 18
name: certified
title: Certified envelopes (invariant-ellipsoid LMI certificates)
summary: >
  Every design is certified by an invariant ellipsoid of the tracking error with one 3x3 block per joint (a
  decentralized vector Lyapunov function), found by semidefinite programming over interval enclosures of the
  arm's model-B matrices on a region that holds the desired motion plus the certified errors, for every payload
  of the range; the robust term enters by its sector bound, the Method 2 coordinator by its boundedness, the
  1 ms zero-order hold by an input-delay Lyapunov-Krasovskii functional. Designs are certified with the hold
  (the digital controller as it runs) and some in continuous time (the hold not covered), and each certified
  radius eta is compared with the largest error of the runs at both ends of the payload range. The region-form
  cases carry the decentralized nominal feed-forward (without it the disturbance bound is the whole voltage the
  motion needs); the tube-form cases (docs/certificates.md §8) carry the inverse-dynamics feed-forward and
  enclose the error dynamics along the desired motion: the tube_* cases on sampled bounds (an estimate), the
  proof_* cases on interval bounds (a proof; a few minutes of solving each, so they run in the full reproduction
  only, and the claims on them are decided there). Supply limit: the drives' 40 V (the certificate requires its
  voltage bound below it).
robot: puma3
payload_range: [0, 2.5]
horizon: 3.0
step: 1.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40}
quick: {step: 2.0e-4, horizon: 2.5}
cases:
  linear: {controller: linear, options: {feedforward: true}, label: linear + ff, loads: [0, 2.5],
           certify: {bounds_method: interval, quick_bounds_method: sampled}}
  local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff, loads: [0, 2.5],
          certify: {bounds_method: interval, quick_bounds_method: sampled}}
  hier2: {controller: hier2, preset: documented, options: {feedforward: true}, label: hierarchical M2 + ff,
          loads: [0, 2.5], certify: {bounds_method: interval, quick_bounds_method: sampled}}
  linear_ct: {controller: linear, options: {feedforward: true}, label: "linear + ff, continuous-time certificate",
              loads: [2.5], certify: {bounds_method: interval, quick_bounds_method: sampled, control_period: 0}}
  wide_local: {controller: local, preset: documented, options: {feedforward: true}, label: "local + ff, 0-20 kg",
               payload_range: [0, 20], loads: [0, 20],
               certify: {bounds_method: interval, quick_bounds_method: sampled}}
  hd_linear: {controller: linear, options: {feedforward: true}, label: linear + ff, robot: puma3-hd, loads: [0, 2.5],
              certify: {bounds_method: interval, quick_bounds_method: sampled, margins: [0.1, 0.5, 30]}}
  hd_local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff, robot: puma3-hd,
             loads: [0, 2.5], certify: {bounds_method: interval, quick_bounds_method: sampled, margins: [0.1, 0.5, 30]}}
  hd_linear_ct: {controller: linear, options: {feedforward: true}, robot: puma3-hd, loads: [0, 2.5],
                 label: "linear + ff, continuous-time certificate",
                 certify: {bounds_method: interval, quick_bounds_method: sampled, margins: [0.1, 0.5, 30],
                           control_period: 0}}
  tube_linear: {controller: linear, options: {feedforward: true, feedforward_model: inverse-dynamics},
                label: "linear + inverse-dynamics ff, tube form", loads: [0, 1.25, 2.5],
                certify: {bounds_method: sampled, form: tube, margins: [0.01, 0.3, 15]}}
  # the documented layer at the 1 ms sampling limit: its LMIs are infeasible, and the solver takes about 8 minutes
  # to say so (sampled tube, measured on 2 cores), so the quick mode leaves it out
  tube_local: {controller: local, preset: documented,
               options: {feedforward: true, feedforward_model: inverse-dynamics},
               label: "local + inverse-dynamics ff, tube form", loads: [0, 2.5], quick: false,
               certify: {bounds_method: sampled, form: tube, margins: [0.01, 0.3, 15]}}
  tube_local_tl2: {controller: local, preset: documented,
                   options: {feedforward: true, feedforward_model: inverse-dynamics, layer_period_s: 2.0e-3},
                   label: "local + inverse-dynamics ff, layer designed for 2 ms, tube form", loads: [0, 2.5],
                   certify: {bounds_method: sampled, form: tube, margins: [0.01, 0.3, 15]}}
  # the proofs: the same tube form on interval bounds (docs/certificates.md §8), 64 segments, the tube
  # 10 mrad / 0.2 rad/s / 32 rad/s^2; a few minutes of solving each, so the full run only
  proof_linear: {controller: linear, options: {feedforward: true, feedforward_model: inverse-dynamics},
                 label: "linear + inverse-dynamics ff, tube form, interval bounds", loads: [0, 1.25, 2.5],
                 quick: false, certify: {bounds_method: interval, form: tube, margins: [0.01, 0.2, 32]}}
  proof_local: {controller: local, preset: documented,
                options: {feedforward: true, feedforward_model: inverse-dynamics, layer_period_s: 3.0e-3},
                label: "local + inverse-dynamics ff, layer designed for 3 ms, tube form, interval bounds",
                loads: [0, 1.25, 2.5], quick: false,
                certify: {bounds_method: interval, form: tube, margins: [0.01, 0.2, 32]}}
  # the certified payload envelopes: each law designed and certified on [0, h] for the h of a bisection (to
  # 0.5 kg) up to the robot file's 20 kg; the tube form on sampled bounds (an estimate: the interval tube takes
  # minutes per evaluation), block P; about 8 certificates each, so the full run only
  env_linear: {controller: linear, options: {feedforward: true, feedforward_model: inverse-dynamics},
               label: "linear + inverse-dynamics ff, payload envelope", loads: [2.5], quick: false,
               certify: {bounds_method: sampled, form: tube, margins: [0.01, 0.3, 15], envelope: [0, 20, 0.5]}}
  env_local: {controller: local, preset: documented,
              options: {feedforward: true, feedforward_model: inverse-dynamics, layer_period_s: 2.0e-3},
              label: "local (layer for 2 ms) + inverse-dynamics ff, payload envelope", loads: [2.5], quick: false,
              certify: {bounds_method: sampled, form: tube, margins: [0.01, 0.3, 15], envelope: [0, 20, 0.5]}}
  env_global: {controller: global, preset: documented,
               options: {feedforward: true, feedforward_model: inverse-dynamics, layer_period_s: 2.0e-3},
               label: "global (layer for 2 ms) + inverse-dynamics ff, payload envelope", loads: [2.5], quick: false,
               certify: {bounds_method: sampled, form: tube, margins: [0.01, 0.3, 15], envelope: [0, 20, 0.5]}}
  env_hier2: {controller: hier2, preset: documented,
              options: {feedforward: true, feedforward_model: inverse-dynamics, layer_period_s: 2.0e-3},
              label: "hierarchical M2 (layer for 2 ms) + inverse-dynamics ff, payload envelope", loads: [2.5],
              quick: false,
              certify: {bounds_method: sampled, form: tube, margins: [0.01, 0.3, 15], envelope: [0, 20, 0.5]}}
  env_hd_linear: {controller: linear, options: {feedforward: true, feedforward_model: inverse-dynamics},
                  robot: puma3-hd, label: "linear + inverse-dynamics ff, payload envelope", loads: [2.5],
                  quick: false,
                  certify: {bounds_method: sampled, form: tube, margins: [0.01, 0.3, 15], envelope: [0, 20, 0.5]}}
  env_hd_local: {controller: local, preset: documented, robot: puma3-hd,
                 options: {feedforward: true, feedforward_model: inverse-dynamics, layer_period_s: 2.0e-3},
                 label: "local (layer for 2 ms) + inverse-dynamics ff, payload envelope", loads: [2.5],
                 quick: false,
                 certify: {bounds_method: sampled, form: tube, margins: [0.01, 0.3, 15], envelope: [0, 20, 0.5]}}
tables:
  - name: envelopes
    title: "Certified payload envelopes: the largest [0, h] kg (h <= 20) on which each law, designed for [0, h], is certified (tube form, sampled bounds: an estimate)"
    rows: case_label
    columns:
      - {label: puma3, select: {case: [env_linear, env_local, env_global, env_hier2]},
         values: [cert.envelope_hi, cert.envelope_limited, cert.holds, cert.eta]}
      - {label: puma3-hd, select: {case: [env_hd_linear, env_hd_local]},
         values: [cert.envelope_hi, cert.envelope_limited, cert.holds, cert.eta]}
  - name: certificates
    title: "Invariant-ellipsoid certificates (block-diagonal P) and the simulated errors"
    rows: case_label
    columns:
      - {label: "puma3, 0-2.5 kg", select: {case: [linear, local, hier2, linear_ct], payload: 2.5},
         values: [cert.holds, cert.decay_rate, cert.eta, max_e_q, cert.u_bound_max]}
      - {label: "puma3-hd, 0-2.5 kg", select: {case: [hd_linear, hd_local, hd_linear_ct], payload: 2.5},
         values: [cert.holds, cert.decay_rate, cert.eta, max_e_q, cert.u_bound_max]}
      - {label: "puma3, 0-2.5 kg, tube form",
         select: {case: [tube_linear, tube_local, tube_local_tl2, proof_linear, proof_local], payload: 2.5},
         values: [cert.holds, cert.bounds_rigorous, cert.decay_rate, cert.eta, max_e_q, cert.u_bound_max]}
figures:
  - {file: fig18_2_payload_envelopes, kind: envelope, quick: false,
     select: {case: [env_linear, env_local, env_global, env_hier2, env_hd_linear, env_hd_local]},
     title: "Certified payload envelopes (tube form, sampled bounds, block P, the 1 ms controller covered)"}
  - {file: fig18_1_error_over_eta, kind: eta_ratio,
     select: {case: [linear, local, hier2, linear_ct, hd_linear, hd_local, hd_linear_ct, tube_linear, tube_local,
                     tube_local_tl2, proof_linear, proof_local]},
     title: "Simulated error over the certified radius (where an ellipsoid was found)"}
claims:
  - id: 18p
    text: >
      The linear law's certified payload envelope on puma3 reaches at least 2 kg (the law designed and certified
      on [0, h], tube form, sampled bounds, the 1 ms controller covered; the bisection resolves 0.5 kg, so the
      rated 2.5 kg itself is claim 18g's; full run only).
    source: manipctl behaviour target
    expect: none
    rule: {type: certificate, select: {case: [env_linear]}, require: [{field: envelope_hi, op: ">=", value: 2.0}]}
  - id: 18q
    text: "Stretch: some law's certified envelope covers puma3's whole 0-20 kg range, or puma3-hd's."
    source: manipctl behaviour target
    expect: none
    rule: {type: certificate, quantifier: any,
           select: {case: [env_linear, env_local, env_global, env_hier2, env_hd_linear, env_hd_local]},
           require: [{field: envelope_hi, op: ">=", value: 20}]}
  - id: 18a
    text: >
      On puma3 with its real gears the linear and local laws are certified over the rated payload 0-2.5 kg, with
      proven bounds and the 1 ms digital controller covered (tube form on interval bounds, block-diagonal P, the
      local law inside its boundary layer, the certified set inside the tube; full run only).
    source: manipctl behaviour target
    expect: none
    rule: {type: certificate, select: {case: [proof_linear, proof_local]},
           require: [{field: holds, op: "==", value: true}, {field: bounds_rigorous, op: "==", value: true}]}
  - id: 18m
    text: >
      Every simulated error of the proven designs stays inside its joint's certified radius (error / eta <= 1).
    source: the certificate (a proof for the model it was computed on; this checks the implementation)
    expect: none
    rule: {type: inside_eta, joints: all, select: {case: [proof_linear, proof_local]}}
  - id: 18n
    text: For the proven designs, eta is within 10x of the largest simulated error of its joint (error / eta >= 0.1).
    source: manipctl behaviour target
    expect: none
    rule: {type: inside_eta, joints: all, op: ">=", threshold: 0.1, select: {case: [proof_linear, proof_local]}}
  - id: 18o
    text: >
      In the region form (the errors anywhere in the region around the motion, with the decentralized feed-forward)
      the linear and local laws are certified over 0-2.5 kg with proven bounds and the 1 ms controller covered.
    source: manipctl behaviour target
    expect: none
    rule: {type: certificate, select: {case: [linear, local]},
           require: [{field: holds, op: "==", value: true}, {field: bounds_rigorous, op: "==", value: true}]}
  - id: 18b
    text: On puma3 over 0-2.5 kg Method 2 is certified too, and in continuous time the linear law.
    source: manipctl behaviour target
    expect: none
    rule: {type: certificate, select: {case: [hier2, linear_ct]}, require: [{field: holds, op: "==", value: true}]}
  - id: 18c
    text: "Stretch: on puma3 the local law is certified over the whole 0-20 kg range."
    source: manipctl behaviour target
    expect: none
    rule: {type: certificate, select: {case: [wide_local]}, require: [{field: holds, op: "==", value: true}]}
  - id: 18d
    text: On puma3-hd the linear and local laws are certified over 0-2.5 kg with the 1 ms controller covered.
    source: manipctl behaviour target
    expect: none
    rule: {type: certificate, select: {case: [hd_linear, hd_local]}, require: [{field: holds, op: "==", value: true}]}
  - id: 18e
    text: >
      On puma3-hd the continuous-time certificate of the linear law holds, and every simulated error stays inside
      its joint's certified radius (error / eta <= 1).
    source: the certificate (a proof; this checks the implementation)
    expect: none
    rule: {type: inside_eta, joints: all, select: {case: [hd_linear_ct]}}
  - id: 18f
    text: Where it holds, the certified radius is within 10x of the largest simulated error of its joint (error / eta >= 0.1).
    source: manipctl behaviour target
    expect: none
    rule: {type: inside_eta, joints: all, op: ">=", threshold: 0.1, select: {case: [hd_linear_ct]}}
  - id: 18g
    text: >
      On puma3 with its real gears and the 40 V drives, the linear law with the inverse-dynamics feed-forward is
      certified over 0-2.5 kg with the 1 ms digital controller covered (tube form, the hold by an input-delay
      functional, block-diagonal P; sampled bounds: an estimate, not a proof).
    source: manipctl behaviour target
    expect: none
    rule: {type: certificate, select: {case: [tube_linear]}, require: [{field: holds, op: "==", value: true}]}
  - id: 18h
    text: >
      The same for the local law with its sampling-aware layer at the sampling limit (the documented design),
      certified inside its boundary layer (sector 'layer': the ellipsoid inside every joint's layer, where the
      robust term is the linear -g s).
    source: manipctl behaviour target
    expect: none
    rule: {type: certificate, select: {case: [tube_local]}, require: [{field: holds, op: "==", value: true}]}
  - id: 18k
    text: >
      The same for the local law whose layer gain is designed for 2 ms (half the gain at the 1 ms sampling limit),
      inside its boundary layer (with interval bounds this design is a proof: docs/certificates.md §8).
    source: manipctl behaviour target
    expect: none
    rule: {type: certificate, select: {case: [tube_local_tl2]}, require: [{field: holds, op: "==", value: true}]}
  - id: 18l
    text: Every simulated error of that local design stays inside its joint's certified radius (error / eta <= 1).
    source: the certificate (a proof for the model it was computed on; this checks the implementation)
    expect: none
    rule: {type: inside_eta, joints: all, select: {case: [tube_local_tl2]}}
  - id: 18i
    text: >
      Every simulated error of the certified tube-form design stays inside its joint's certified radius
      (error / eta <= 1).
    source: the certificate (a proof for the model it was computed on; this checks the implementation)
    expect: none
    rule: {type: inside_eta, joints: all, select: {case: [tube_linear]}}
  - id: 18j
    text: For the tube-form certificate, eta is within 10x of the largest simulated error of its joint (error / eta >= 0.1).
    source: manipctl behaviour target
    expect: none
    rule: {type: inside_eta, joints: all, op: ">=", threshold: 0.1, select: {case: [tube_linear]}}
