# A decaying shear wave in a periodic box: u_x = U sin(2 pi y / W) decays as
# exp(-nu (2 pi / W)^2 t) (tests/solver/test_conservation.py).
name: shear-wave-32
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
  pressure_gradient: 0.0
  initial:
    type: shear_wave
    amplitude: 1.0e-3
    wavenumber: 1
walls:
  type: none
run:
  time: 1.6e-6
output:
  series_interval: 100
  profile_interval: 100
  profile_bins: 32
