/* Benchmark harness for a generated casadi-am step (hand-written; copied by the generator).
 *
 * Times one call of cam_step() many times and prints one JSON line: the median and p99 time
 * of one call in microseconds, and the number of heap allocations made inside the loop
 * (counted through the linker's --wrap=malloc/calloc/realloc, which the Makefile adds). The
 * loop starts with iterations/10 untimed calls (at least 100) to warm caches and the clock;
 * their allocations are counted too, but for the first call's (the OSQP adapter sets its
 * solver up on the first step's data: see cam_qp_osqp.c).
 *
 * Workloads: with a file argument, the recorded inputs in it (raw doubles, CAM_N_IN_TOTAL
 * per period, as `casadi-am codegen --check` writes closed_loop_inputs.bin from runs of the
 * paper's experiments), replayed in order and cyclically: what the controller meets in
 * closed loop, the solver warm started from the previous period. Without it, random inputs:
 * the command input varies independently by up to +-1.5 per call (saturating, many active
 * limits, no continuity for the warm start): a stress workload.
 *
 * Usage: ./cam_bench [iterations] [inputs.bin]
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define CAM_BENCH
#include "cam_io.h"
#include "cam_step.h"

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

/* The recorded inputs, converted to casadi_real (NULL and *count = 0 when none given). */
static casadi_real *read_inputs(const char *path, long *count) {
  FILE *f = fopen(path, "rb");
  long bytes, k, n;
  double *raw;
  casadi_real *sets;
  *count = 0;
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  bytes = ftell(f);
  fseek(f, 0, SEEK_SET);
  n = bytes / (long)(CAM_N_IN_TOTAL * sizeof(double));
  raw = (double *)malloc((size_t)(n * CAM_N_IN_TOTAL) * sizeof(double));
  sets = (casadi_real *)malloc((size_t)(n * CAM_N_IN_TOTAL) * sizeof(casadi_real));
  if (!raw || !sets || fread(raw, sizeof(double), (size_t)(n * CAM_N_IN_TOTAL), f) !=
                           (size_t)(n * CAM_N_IN_TOTAL)) {
    fclose(f);
    free(raw);
    free(sets);
    return NULL;
  }
  fclose(f);
  for (k = 0; k < n * CAM_N_IN_TOTAL; ++k) sets[k] = (casadi_real)raw[k];
  free(raw);
  *count = n;
  return sets;
}

int main(int argc, char **argv) {
  long iters = argc > 1 ? atol(argv[1]) : 20000;
  long warmup = iters / 10 > 100 ? iters / 10 : 100;
  static cam_workspace ws;
  static casadi_real in_buf[CAM_N_IN_TOTAL], out_buf[CAM_N_OUT_TOTAL];
  const casadi_real *in[CAM_N_IN];
  casadi_real *out[CAM_N_OUT];
  casadi_real *recorded = NULL;
  double *times;
  long k, n_recorded = 0, allocs_before, allocs_in_loop, status_counts[3] = {0, 0, 0};
  int i, status;
  unsigned seed = 12345u;

  if (argc > 2) {
    recorded = read_inputs(argv[2], &n_recorded);
    if (!recorded || n_recorded == 0) {
      fprintf(stderr, "could not read recorded inputs from %s\n", argv[2]);
      return 1;
    }
  }
  times = (double *)malloc((size_t)iters * sizeof(double));
  if (!times || iters < 1) return 1;
  for (i = 0; i < CAM_N_IN; ++i) in[i] = in_buf + cam_in_offset[i];
  for (i = 0; i < CAM_N_OUT; ++i) out[i] = out_buf + cam_out_offset[i];
  cam_nominal_inputs(in_buf);
  if (cam_init(&ws) != 0) return 1;
  allocs_before = n_alloc;
  for (k = -warmup; k < iters; ++k) {
    long j = k + warmup;
    double t0, t1;
    /* Counted from the second step on: OSQP sets up on the first step's data. */
    if (j == 1) allocs_before = n_alloc;
    if (recorded) {
      memcpy(in_buf, recorded + (j % n_recorded) * CAM_N_IN_TOTAL, sizeof(in_buf));
    } else {
      seed = seed * 1103515245u + 12345u;
      cam_perturb_inputs(in_buf, seed);
    }
    t0 = now_us();
    status = cam_step(&ws, in, out);
    t1 = now_us();
    if (status < 0) return 2;
    if (k < 0) continue;
    times[k] = t1 - t0;
    status_counts[status > 2 ? 2 : status]++;
  }
  allocs_in_loop = n_alloc - allocs_before;
  cam_free(&ws);
  qsort(times, (size_t)iters, sizeof(double), cmp_double);
  printf("{\"workload\": \"%s\", \"iterations\": %ld, \"median_us\": %.4f, \"p99_us\": %.4f, "
         "\"mallocs_in_loop\": %ld, \"status_counts\": [%ld, %ld, %ld]}\n",
         recorded ? "closed-loop" : "random", iters, times[iters / 2],
         times[(long)(0.99 * (double)iters)], allocs_in_loop, status_counts[0],
         status_counts[1], status_counts[2]);
  free(times);
  free(recorded);
  return allocs_in_loop == 0 ? 0 : 3;
}
