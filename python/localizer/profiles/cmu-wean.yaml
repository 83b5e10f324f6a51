# The CMU 16-833 robot on the Wean Hall map (../shared/data/cmu-wean): `localizer run --profile cmu-wean`,
# or `profile: cmu-wean` in a configuration file (whose other keys, and the flags, override these).
#
# wean.dat is drawn with thick walls and misfits the robot's scans by 15-25 cm at every angle and
# distance (the readings land beyond the map's walls), more than a hit width derived from the map
# (10 cm cells) and the laser (a few cm) allows: the beam model needs a hit Gaussian 1 m wide on
# 0.2 m table cells, and a strong squash, to stay on the map's walls. These are the values the Wean
# logs were localized with before the defaults followed the map and the laser.
#
# The global start's 200,000 particles are weighed for several scans while tempering keeps the
# cloud spread, and on a spread cloud the giant lookup table casts about 5x faster than CDDT. The
# map is small (800 x 800 cells: 132 MiB at 108 bins, built once in a few seconds, then read from
# the caster cache), and at a 1 m hit width its coarser headings cost nothing measurable (both
# logs, 10 seeds each, end at the robot's place with either method: BENCHMARKS.md).
ray_casting:
  method: glt
beam:
  metres_per_cell: 0.2
  table_width: 410        # 409 x 0.2 m = 81.8 m, the laser's range
  sigma_hit: 1.0          # metres (5 table cells)
  lambda_short: 0.25      # per metre (0.05 per 0.2 m cell)
  squash: 0.1
likelihood_field:
  sigma_hit: 0.2          # AMCL's laser_sigma_hit: wider than the derived 0.1 m, for the misfit
  squash: 1.0
likelihood_field_prob:
  sigma_hit: 0.2
  squash: 1.0
