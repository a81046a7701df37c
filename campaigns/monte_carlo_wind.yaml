# Monte Carlo under wind and sensor noise: the paper's mission flown 200 times in a steady
# wind of random speed and direction (east and north components uniform in +-2 m/s) with
# light Dryden turbulence, rotor and frame drag, and the simulated estimator's errors; each
# run with its own seed of the turbulence field and the sensor errors. The paper's bounds are
# not meant for wind: the report gives the percentiles (50, 95, 99) of the formation error.
# The wind components are list items of environment.wind, so `set:` gives the list first.
name: monte_carlo_wind
description: >-
  Paper mission in a +-2 m/s wind (east, north) with light turbulence and noisy sensors,
  distinct seeds.
mission: ../missions/paper_lemniscate.yaml
runs: 200
seed: 9
set:
  expect: null
  vehicle.aerodynamics: true
  environment.wind: [0.0, 0.0, 0.0]
  environment.turbulence: {intensity: light}
  vehicle.sensors: {position: [0.02, 0.02, 0.03], velocity: [0.02, 0.02, 0.02]}
random:
  environment.wind[0]: {uniform: [-2.0, 2.0]}
  environment.wind[1]: {uniform: [-2.0, 2.0]}
  environment.seed: {seed: true}
  vehicles[0].start.x: {normal: [0.0, 0.05], relative: true}
  vehicles[1].start.x: {normal: [0.0, 0.05], relative: true}
report:
  metric: formation_max_mm
