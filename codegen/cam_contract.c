/* The step's calling contract, checked (hand-written; copied by the generator): built with
 * AddressSanitizer and UBSan by `make sanitize`, and run by casadi-am's `check`. A step
 * before init, a NULL workspace, input or output pointer are refused with their negative
 * codes and write nothing; init twice releases the first set-up, and free twice is harmless
 * (LeakSanitizer, at exit, fails the run on anything left allocated).
 * Exit status: 0 kept, 10 + the number of the broken clause otherwise.
 */
#include <stdio.h>

#include "cam_io.h"
#include "cam_step.h"

int main(void) {
  static cam_workspace ws;
  static casadi_real in_buf[CAM_N_IN_TOTAL], out_buf[CAM_N_OUT_TOTAL];
  const casadi_real *in[CAM_N_IN];
  casadi_real *out[CAM_N_OUT], *saved;
  int i;
  for (i = 0; i < CAM_N_IN; ++i) in[i] = in_buf + cam_in_offset[i];
  for (i = 0; i < CAM_N_OUT; ++i) out[i] = out_buf + cam_out_offset[i];
  cam_nominal_inputs(in_buf);
  if (cam_step(&ws, in, out) != CAM_ERR_NOT_READY) return 10;
  if (cam_init(NULL) != CAM_ERR_ARGUMENT) return 11;
  if (cam_init(&ws) != 0 || cam_init(&ws) != 0) return 12; /* the second releases the first */
  if (cam_step(&ws, in, out) < 0) return 13;
  if (cam_step(NULL, in, out) != CAM_ERR_ARGUMENT) return 14;
  if (cam_step(&ws, NULL, out) != CAM_ERR_ARGUMENT) return 15;
  if (cam_step(&ws, in, NULL) != CAM_ERR_ARGUMENT) return 16;
  saved = out[CAM_N_OUT - 1];
  out[CAM_N_OUT - 1] = NULL;
  if (cam_step(&ws, in, out) != CAM_ERR_ARGUMENT) return 17;
  out[CAM_N_OUT - 1] = saved;
  in[0] = NULL;
  if (cam_step(&ws, in, out) != CAM_ERR_ARGUMENT) return 18;
  in[0] = in_buf + cam_in_offset[0];
  if (cam_step(&ws, in, out) < 0) return 19;
  cam_free(&ws);
  cam_free(&ws);
  cam_free(NULL);
  if (cam_step(&ws, in, out) != CAM_ERR_NOT_READY) return 20;
  puts("contract kept");
  return 0;
}
