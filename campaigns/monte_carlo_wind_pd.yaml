# The wind Monte Carlo of monte_carlo_wind.yaml with the paper's PD laws (ki: 0): the same
# seed, so run k draws the same wind, turbulence field, sensor errors and starts as run k
# there, and the two tables compare run by run. Laws (17)/(23) have no integral action: a
# steady push d leaves d / (m k_p) (see `formation budget`).
#
# The wind components are list items of environment.wind, so `set:` gives the list first.
name: monte_carlo_wind_pd
description: >-
  Paper mission, the paper's PD laws, in a +-2 m/s wind (east, north) with light turbulence
  and noisy sensors, distinct seeds (the draws of monte_carlo_wind.yaml).
mission: ../missions/paper_lemniscate.yaml
runs: 100
seed: 9
set:
  expect: null
  gains.position.ki: 0.0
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
