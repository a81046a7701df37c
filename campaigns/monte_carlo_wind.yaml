# Monte Carlo under wind and sensor noise: the paper's mission flown 100 times in a steady
# wind of random speed and direction (east and north components uniform in +-2 m/s) with
# light Dryden turbulence, rotor and frame drag, and the simulated estimator's errors; each
# run with its own seed of the turbulence field and the sensor errors. The paper's bounds are
# not meant for wind: the report gives the percentiles (50, 95, 99) of the formation error.
#
# Flown with the integral term k_i = 0.3 (gcs/control/integral.py, an extension of the paper): the
# paper's PD laws leave a steady push d the error d / (m k_p) (about 1 m at 2 m/s on this
# airframe), so a PD Monte Carlo mostly measures the wind speed drawn; with the integral the
# steady part is gone and the distribution shows what the turbulence, the drag of the path's
# own motion and the sensors leave. monte_carlo_wind_pd.yaml is the same 100 draws with the
# paper's law (ki: 0); monte_carlo_wind_matched.yaml the same with turbulence as strong as the
# winds drawn ("light" is MIL-F-8785C's turbulence of a 15 kt wind: sigma_u = 1.51 m/s here).
#
# The wind components are list items of environment.wind, so `set:` gives the list first.
name: monte_carlo_wind
description: >-
  Paper mission with the integral term k_i = 0.3 in a +-2 m/s wind (east, north) with light
  turbulence and noisy sensors, distinct seeds.
mission: ../missions/paper_lemniscate.yaml
runs: 100
seed: 9
set:
  expect: null
  gains.position.ki: 0.3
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
