/* The step alone as a whole image (hand-written; copied by the generator): cam_init and one
 * cam_step on the nominal inputs, linked with the start-up and every library function they
 * reach (libm, newlib's malloc) and nothing else, so that `make mcu-size` reports the flash
 * and static RAM a flight controller gives the step. Exit status 0, or 1 (init failed), 2 (a
 * negative step status).
 */
#include "cam_io.h"
#include "cam_step.h"

int main(void) {
  static cam_workspace ws;
  static casadi_real in_buf[CAM_N_IN_TOTAL], out_buf[CAM_N_OUT_TOTAL];
  const casadi_real *in[CAM_N_IN];
  casadi_real *out[CAM_N_OUT];
  int i, status;
  for (i = 0; i < CAM_N_IN; ++i) in[i] = in_buf + cam_in_offset[i];
  for (i = 0; i < CAM_N_OUT; ++i) out[i] = out_buf + cam_out_offset[i];
  cam_nominal_inputs(in_buf);
  if (cam_init(&ws) != 0) return 1;
  status = cam_step(&ws, in, out);
  cam_free(&ws);
  return status < 0 ? 2 : 0;
}
