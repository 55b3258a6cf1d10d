# Regression: a decaying shear wave in a periodic box, 2 x 32 x 2 nodes, 1000 steps.
name: regress-shear-wave
domain:
  length: 0.4e-6
  width: 6.4e-6
  depth: 0.4e-6
lattice:
  dx: 0.2e-6
  tau: 1.0
fluid:
  density: 1000.0
  viscosity: 1.0e-6
  initial:
    type: shear_wave
    amplitude: 1.0e-3
    wavenumber: 2
walls:
  type: none
run:
  steps: 1000
output:
  series_interval: 50
  profile_interval: 250
  profile_bins: 32
