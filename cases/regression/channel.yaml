# Regression: clear fluid between smooth walls, 4 x 16 x 4 nodes, forced, 2000 steps (the
# Poiseuille profile developing). `make regress` compares it with reference/channel.h5.
name: regress-channel
domain:
  length: 1.6e-6
  width: 6.4e-6
  depth: 1.6e-6
lattice:
  dx: 0.4e-6
  tau: 0.8
fluid:
  density: 1000.0
  viscosity: 1.0e-6
  pressure_gradient: 1.0e+5
walls:
  type: smooth
run:
  steps: 2000
output:
  series_interval: 100
  profile_interval: 500
  profile_bins: 16
