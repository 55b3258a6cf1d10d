/* STREAM-style memory bandwidth of one core (McCalpin's copy and triad), for the roofline of
   the fluid benchmark. Bytes counted as STREAM counts them: copy 16, triad 24 per element.
   Usage: stream [elements]; prints one JSON object. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double now(void)
{
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv)
{
  const size_t n = argc > 1 ? strtoull(argv[1], NULL, 10) : (size_t)1 << 25; // 256 MiB per array
  const int    repeat = 8;
  double      *a = malloc(n * sizeof(double)), *b = malloc(n * sizeof(double)), *c = malloc(n * sizeof(double));
  double       copy = 1e30, triad = 1e30;

  if (!a || !b || !c) return 1;
  for (size_t i = 0; i < n; i++) {
    a[i] = 1.0;
    b[i] = 2.0;
    c[i] = 0.0;
  }
  for (int r = 0; r < repeat; r++) {
    double t = now();
    for (size_t i = 0; i < n; i++) c[i] = a[i];
    t = now() - t;
    copy = t < copy ? t : copy;
    t = now();
    for (size_t i = 0; i < n; i++) a[i] = b[i] + 3.0 * c[i];
    t = now() - t;
    triad = t < triad ? t : triad;
  }
  printf("{\"elements\": %zu, \"copy_GBps\": %.4f, \"triad_GBps\": %.4f, \"check\": %g}\n", n, 16.0 * n / copy / 1e9, 24.0 * n / triad / 1e9, a[n / 2] + c[n / 3]);
  free(a);
  free(b);
  free(c);
  return 0;
}
