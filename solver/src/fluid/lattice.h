/* lattice.h: the D3Q27 velocity set (the paper's 2.2): directions, weights, opposites. */

#ifndef LBDEM_LATTICE_H
#define LBDEM_LATTICE_H

/* Rest, 6 faces, 12 edges, 8 corners; c_s^2 = 1/3. Direction i and LATTICE_OPP[i] point
   opposite ways. */
#define LATTICE_Q 27
#define LATTICE_CS2 (1.0 / 3.0)

static const int LATTICE_C[LATTICE_Q][3] = {
  {0, 0, 0},                                                                                                                                       /* rest */
  {1, 0, 0},   {-1, 0, 0},  {0, 1, 0},   {0, -1, 0},  {0, 0, 1},   {0, 0, -1},                                                                    /* faces */
  {1, 1, 0},   {-1, -1, 0}, {1, -1, 0},  {-1, 1, 0},  {1, 0, 1},   {-1, 0, -1}, {1, 0, -1}, {-1, 0, 1}, {0, 1, 1}, {0, -1, -1}, {0, 1, -1}, {0, -1, 1}, /* edges */
  {1, 1, 1},   {-1, -1, -1}, {1, 1, -1}, {-1, -1, 1}, {1, -1, 1},  {-1, 1, -1}, {-1, 1, 1}, {1, -1, -1},                                         /* corners */
};

static const double LATTICE_W[LATTICE_Q] = {
  8.0 / 27,
  2.0 / 27,  2.0 / 27,  2.0 / 27,  2.0 / 27,  2.0 / 27,  2.0 / 27,
  1.0 / 54,  1.0 / 54,  1.0 / 54,  1.0 / 54,  1.0 / 54,  1.0 / 54,  1.0 / 54,  1.0 / 54,  1.0 / 54,  1.0 / 54,  1.0 / 54,  1.0 / 54,
  1.0 / 216, 1.0 / 216, 1.0 / 216, 1.0 / 216, 1.0 / 216, 1.0 / 216, 1.0 / 216, 1.0 / 216,
};

static const int LATTICE_OPP[LATTICE_Q] = {0, 2, 1, 4, 3, 6, 5, 8, 7, 10, 9, 12, 11, 14, 13, 16, 15, 18, 17, 20, 19, 22, 21, 24, 23, 26, 25};

#endif
