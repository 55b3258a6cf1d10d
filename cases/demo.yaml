# The built-in demo (`make demo`): a dense suspension flowing down a planar channel between rough
# walls, after the paper's section 3.1 scaled down to run in minutes on 2 cores: the P2 Weibull
# size distribution (1 to 3.9 um in steps of 0.1 um) at phi = 0.3, at the paper's lattice spacing
# (the smallest particles 2.5 dx in radius), in a channel 16 um wide (the paper's is 100 um) and
# 16 um long and deep, driven ten times harder than the paper's 2 MPa/m so that it travels five
# channel widths. The plots show the velocity profile blunted by the particles, their
# concentration across the channel, and the dispersion C and segregation C_sigma along L/W.
name: demo-suspension
domain:
  length: 16.0e-6
  width: 16.0e-6
  depth: 16.0e-6
lattice:
  dx: 0.4e-6
  tau: 1.0
fluid:
  density: 1000.0
  viscosity: 1.0e-6
  pressure_gradient: 2.0e7
walls:
  type: rough                 # wall spheres of the smallest radius, 1 um
particles:
  volume_fraction: 0.3
  density: 1000.0
  psd:
    type: weibull             # the paper's P2
    shape: 1.0
    scale: 1.3e-6
    min_radius: 1.0e-6
    max_radius: 3.9e-6
    radius_step: 0.1e-6
  contact:
    young_modulus: 1.0e7
    poisson_ratio: 0.3
    restitution: 0.8
    friction: 0.5
  seed: 1
dem:
  substeps: auto
run:
  length_over_width: 5
output:
  file: demo.h5
  series_interval: 200
  profile_interval: 2000
  profile_bins: 10
