# Plane Poiseuille flow between smooth walls, 16 nodes across: the profile against the
# parabola G y (W - y) / (2 rho nu) (tests/solver/test_poiseuille.py runs 8, 16 and 32).
name: poiseuille-16
domain:
  length: 1.6e-6
  width: 6.4e-6
  depth: 1.6e-6
lattice:
  dx: 0.4e-6
  tau: 1.0
fluid:
  density: 1000.0
  viscosity: 1.0e-6
  pressure_gradient: 1.0e5
walls:
  type: smooth
run:
  time: 8.2e-5
output:
  series_interval: 100
  profile_interval: 1000
  profile_bins: 16
