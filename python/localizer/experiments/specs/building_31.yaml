# A small sweep of the filter on simulated drives in MIT building 31: 2 particle counts x 2
# ray-casting methods x 4 random draws of the beam model's sigma_hit x 3 seeds = 48 cases.
# From the project root:
#
#     localizer sweep python/localizer/experiments/specs/building_31.yaml --out b31-sweep
map: ../shared/data/mit-stata/building_31.yaml
simulate: {duration: 30, noise: some}
seeds: [1, 2, 3]
initial: tracking
config: {scan.beams: 60, update.min_d: 0.05, update.min_a: 0.05}
grid: {particles: [1000, 5000], ray_casting.method: [rm, cddt]}
random: {draws: 4, beam.sigma_hit: {loguniform: [0.15, 0.6]}}   # metres
