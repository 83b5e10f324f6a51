# The simulation table (python -m localizer.experiments.sim_table) as a sweep: 2 maps x 3 noise
# levels x 3 seeds x 2 modes = 36 cases, the same filter (sim_table.SIM_FILTER: the sensor model
# at its defaults, derived from the map and the laser) and the same figures. From the project root:
#
#     localizer sweep python/localizer/experiments/specs/sim_table.yaml --out sim-sweep
map:
  - ../shared/data/mit-stata/basement_fixed.map.yaml
  - ../shared/data/cmu-wean/wean.dat.gz
simulate: {duration: 60, noise: [none, some, more]}
seeds: [0, 1, 2]
config:
  ray_casting.method: rm
  particles: 5000
  initial_particles_factor: 10.0
  scan.beams: 60
  update.min_d: 0.05
  update.min_a: 0.05
  odometry.alpha1: 0.05
  odometry.alpha2: 0.05
  odometry.alpha3: 0.05
  odometry.alpha4: 0.01
  recovery.alpha_slow: 0.001
  recovery.alpha_fast: 0.1
  resampling.keep_modes: 0
grid:
  mode:  # tracking from a Gaussian around the true start; global from a denser uniform cloud
    - {name: tracking, initial: tracking}
    - {name: global, initial: global, initial_particles_factor: 40.0}
