# What `make regress` compares (cases/regression/regress.py): each case runs on `ranks` ranks and
# its series and profiles are compared with reference/NAME.h5 by `lbdem compare --rtol R
# --scaled` (|a - b| <= rtol (|b| + max |b| of the dataset)). The solver is bitwise identical
# on any rank count and from run to run; the tolerance leaves room for another CPU's libm (glibc
# picks exp, pow and sin variants by CPU features, which may differ in the last bit) and for the
# contacts of the DEM, which amplify such a bit over the steps. The conservation errors
# (mass_error, momentum_error) are round-off: the conservation tests bound them, this does not.
channel:     {ranks: 2, rtol: 1.0e-10}
shear_wave:  {ranks: 2, rtol: 1.0e-10}
dry_packing: {ranks: 2, rtol: 1.0e-8}
suspension:  {ranks: 2, rtol: 1.0e-8}
skip: [mass_error, momentum_error]
