# The wind Monte Carlo of monte_carlo_wind.yaml (the same seed, so the same winds, field
# seeds, sensor errors and starts run by run; k_i = 0.3) with turbulence as strong as the
# winds it flies in. MIL-F-8785C's low-altitude model ties the intensities to the wind at
# 20 ft: sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4 (h in ft,
# 10 ft at least), L_u = L_v = h / (0.177 + 0.000823 h)^1.2, L_w = h. Its "light" turbulence
# is W20 = 15 kt (7.7 m/s): sigma_u = 1.51 m/s, three times the strongest mean wind drawn
# here. This file takes W20 = 2.83 m/s, the largest wind the draws can give (2 sqrt 2; the
# wind at 20 ft is above the wind at the vehicles' 1.5 m): sigma_u = sigma_v = 0.555 m/s,
# sigma_w = 0.283 m/s, the light field's length scales at 10 ft.
#
# The wind components are list items of environment.wind, so `set:` gives the list first.
name: monte_carlo_wind_matched
description: >-
  Paper mission with the integral term k_i = 0.3 in a +-2 m/s wind (east, north) with
  Dryden turbulence of a 2.83 m/s wind and noisy sensors, distinct seeds.
mission: ../missions/paper_lemniscate.yaml
runs: 100
seed: 9
set:
  expect: null
  gains.position.ki: 0.3
  vehicle.aerodynamics: true
  environment.wind: [0.0, 0.0, 0.0]
  environment.turbulence: {sigma: [0.555, 0.555, 0.283], length: [23.055, 23.055, 3.048]}
  vehicle.sensors: {position: [0.02, 0.02, 0.03], velocity: [0.02, 0.02, 0.02]}
random:
  environment.wind[0]: {uniform: [-2.0, 2.0]}
  environment.wind[1]: {uniform: [-2.0, 2.0]}
  environment.seed: {seed: true}
  vehicles[0].start.x: {normal: [0.0, 0.05], relative: true}
  vehicles[1].start.x: {normal: [0.0, 0.05], relative: true}
report:
  metric: formation_max_mm
