/* Benchmark harness for a generated casadi-am step (hand-written; copied by the generator).
 *
 * Runs the step STEP_FN on random inputs many times, reports the median and p99 time of one
 * call in microseconds, and counts heap allocations made inside the timed loop through the
 * linker's --wrap=malloc/calloc/realloc (the Makefile links with them). Prints one JSON line.
 *
 * Build: see the Makefile next to this file. Usage: ./cam_bench [iterations]
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define CAM_BENCH
#include "cam_step.h" /* written by the generator: STEP_FN, STEP_WORK, STEP_N_IN, ... */

static long n_alloc = 0;
void *__real_malloc(size_t size);
void *__real_calloc(size_t n, size_t size);
void *__real_realloc(void *p, size_t size);
void *__wrap_malloc(size_t size) { n_alloc++; return __real_malloc(size); }
void *__wrap_calloc(size_t n, size_t size) { n_alloc++; return __real_calloc(n, size); }
void *__wrap_realloc(void *p, size_t size) { n_alloc++; return __real_realloc(p, size); }

static int cmp_double(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static double now_us(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return 1e6 * (double)ts.tv_sec + 1e-3 * (double)ts.tv_nsec;
}

int main(int argc, char **argv) {
  long iters = argc > 1 ? atol(argv[1]) : 20000;
  static casadi_real in_buf[STEP_N_IN_TOTAL], out_buf[STEP_N_OUT_TOTAL];
  static casadi_real w[STEP_SZ_W + 1];
  static casadi_int iw[STEP_SZ_IW + 1];
  const casadi_real *arg[STEP_SZ_ARG + 1];
  casadi_real *res[STEP_SZ_RES + 1];
  double *times;
  long k, allocs_before, allocs_in_loop;
  int i, mem, status_bad = 0;
  unsigned seed = 12345u;

  times = (double *)malloc((size_t)iters * sizeof(double));
  if (!times) return 1;
  for (i = 0; i < STEP_N_IN; ++i) arg[i] = in_buf + step_in_offset[i];
  for (i = 0; i < STEP_N_OUT; ++i) res[i] = out_buf + step_out_offset[i];
  step_nominal_inputs(in_buf);
  mem = STEP_CHECKOUT();
  allocs_before = n_alloc;
  for (k = 0; k < iters; ++k) {
    seed = seed * 1103515245u + 12345u;
    step_perturb_inputs(in_buf, seed);
    {
      double t0 = now_us();
      if (STEP_FN(arg, res, iw, w, mem)) return 2;
      times[k] = now_us() - t0;
    }
    if (res[STEP_STATUS_INDEX][0] != 0.0) status_bad++;
  }
  allocs_in_loop = n_alloc - allocs_before;
  STEP_RELEASE(mem);
  qsort(times, (size_t)iters, sizeof(double), cmp_double);
  printf("{\"iterations\": %ld, \"median_us\": %.4f, \"p99_us\": %.4f, \"mallocs_in_loop\": %ld, "
         "\"nonzero_status\": %d}\n",
         iters, times[iters / 2], times[(long)(0.99 * (double)iters)], allocs_in_loop, status_bad);
  free(times);
  return allocs_in_loop == 0 ? 0 : 3;
}
