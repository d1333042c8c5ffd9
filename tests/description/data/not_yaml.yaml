name: puma3
joints: [unclosed, list
payload: {mass_range: [0, 1]
