# A robustness campaign for the 3-joint PUMA arm (docs/campaigns.md):
#   manipctl campaign examples/campaign_puma3.yaml --out runs/puma3-campaign
#   manipctl campaign-report runs/puma3-campaign
robot: puma3
designs:
  - name: local
    controller: local
    options: {bounds: ratio, error_scaling: 100, boundary_layer: sampled}
  - name: linear
    controller: linear
scenarios:
  samples: 10000
  seed: 7
  payload: {uniform: [0.0, 20.0]}          # kg
  scale:                                    # multiplies the nominal value, per joint
    motor.resistance: {normal: [1.0, 0.05]}
    link.mass: {uniform: [0.9, 1.1]}
simulation: {duration: 3.0, control_period: 0.001}
metrics: [max_abs_error, rms_error, max_abs_voltage, status]
