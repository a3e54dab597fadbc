/* Verification driver (hand-written; copied by the generator): reads input sets as raw
 * doubles on stdin (STEP_N_IN_TOTAL per set, column-major, in input order), calls the step
 * in its generated precision (double or float), and writes the outputs as raw doubles on
 * stdout. casadi-am's `check` compares them with the symbolic model.
 */
#include <stdio.h>

#include "cam_step.h"

int main(void) {
  static casadi_real in[STEP_N_IN_TOTAL], out[STEP_N_OUT_TOTAL];
  static double in_d[STEP_N_IN_TOTAL], out_d[STEP_N_OUT_TOTAL];
  static casadi_real w[STEP_SZ_W + 1];
  static casadi_int iw[STEP_SZ_IW + 1];
  const casadi_real *arg[STEP_SZ_ARG + 1];
  casadi_real *res[STEP_SZ_RES + 1];
  int i, mem;
  for (i = 0; i < STEP_N_IN; ++i) arg[i] = in + step_in_offset[i];
  for (i = 0; i < STEP_N_OUT; ++i) res[i] = out + step_out_offset[i];
  step_nominal_inputs(in);
  mem = STEP_CHECKOUT();
  while (fread(in_d, sizeof(double), STEP_N_IN_TOTAL, stdin) == (size_t)STEP_N_IN_TOTAL) {
    for (i = 0; i < STEP_N_IN_TOTAL; ++i) in[i] = (casadi_real)in_d[i];
    if (STEP_FN(arg, res, iw, w, mem)) return 2;
    for (i = 0; i < STEP_N_OUT_TOTAL; ++i) out_d[i] = (double)out[i];
    if (fwrite(out_d, sizeof(double), STEP_N_OUT_TOTAL, stdout) != (size_t)STEP_N_OUT_TOTAL) return 3;
  }
  STEP_RELEASE(mem);
  return 0;
}
