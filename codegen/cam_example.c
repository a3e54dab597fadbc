/* Embedding example (hand-written; copied by the generator): one call of the generated step,
 * with statically allocated work arrays, as an onboard loop would make it every period.
 * The generated README lists every input and output with its units, order and size.
 */
#include <stdio.h>

#include "cam_step.h"

int main(void) {
  static casadi_real in_buf[STEP_N_IN_TOTAL], out_buf[STEP_N_OUT_TOTAL];
  static casadi_real w[STEP_SZ_W + 1];
  static casadi_int iw[STEP_SZ_IW + 1];
  const casadi_real *arg[STEP_SZ_ARG + 1];
  casadi_real *res[STEP_SZ_RES + 1];
  int i, mem, flag;
  for (i = 0; i < STEP_N_IN; ++i) arg[i] = in_buf + step_in_offset[i];
  for (i = 0; i < STEP_N_OUT; ++i) res[i] = out_buf + step_out_offset[i];
  step_nominal_inputs(in_buf);
  mem = STEP_CHECKOUT();
  flag = STEP_FN(arg, res, iw, w, mem);
  STEP_RELEASE(mem);
  printf("return %d, status %g\n", flag, (double)res[STEP_STATUS_INDEX][0]);
  for (i = 0; i < STEP_N_OUT; ++i) {
    int j;
    printf("%s:", step_out_name[i]);
    for (j = step_out_offset[i]; j < step_out_offset[i + 1]; ++j) printf(" %.9g", (double)out_buf[j]);
    printf("\n");
  }
  return flag;
}
