# What `python -m gcs.bench.campaign` flies: the paper's mission (the full 100 s) with every
# vehicle's start drawn around the mission's, 5 cm (1 sigma); no grid.
name: bench_paper
mission: ../missions/paper_lemniscate.yaml
runs: 8
seed: 11
random:
  vehicles[0].start.x: {normal: [0.0, 0.05], relative: true}
  vehicles[1].start.x: {normal: [0.0, 0.05], relative: true}
  vehicles[2].start.x: {normal: [0.0, 0.05], relative: true}
