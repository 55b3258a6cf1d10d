# Regression: a dry bidisperse packing (random, FIRE) falling sideways between smooth walls
# under gravity along y, with friction: packing, contacts, walls, migration between ranks.
name: regress-dry-packing
domain:
  length: 8.0e-6
  width: 12.0e-6
  depth: 12.0e-6
lattice:
  dx: 0.4e-6
walls:
  type: smooth
particles:
  density: 1000.0
  volume_fraction: 0.35
  psd:
    type: bidisperse
    small_radius: 1.0e-6
    large_radius: 1.5e-6
    small_number_fraction: 0.7
  contact:
    young_modulus: 1.0e+7
    poisson_ratio: 0.3
    restitution: 0.8
    friction: 0.5
  gravity: [0.0, -1.0e+6, 2.0e+5]
  seed: 7
dem:
  dt: 1.0e-9
run:
  steps: 600
output:
  series_interval: 20
  profile_interval: 200
  profile_bins: 10
