# The built-in demo (`make demo`): pressure-driven flow of water in a planar channel
# 12.8 um wide between smooth walls, at the paper's lattice spacing and pressure gradient,
# run until it is steady (two viscous times W^2 / nu). The parabola it settles on is
# u(y) = G y (W - y) / (2 rho nu), with mean G W^2 / (12 rho nu) = 0.0273 m/s.
name: demo-channel
domain:
  length: 6.4e-6
  width: 12.8e-6
  depth: 3.2e-6
lattice:
  dx: 0.4e-6
  tau: 1.0
fluid:
  density: 1000.0
  viscosity: 1.0e-6
  pressure_gradient: 2.0e6
walls:
  type: smooth
run:
  time: 3.3e-4
output:
  file: demo.h5
  series_interval: 200
  profile_interval: 2000
  profile_bins: 32
