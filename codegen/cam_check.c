/* Verification driver (hand-written; copied by the generator): reads input sets as raw
 * doubles from the file IN (CAM_N_IN_TOTAL per set, column-major, in input order), runs the
 * step on each in turn with one workspace (as a control loop would: the solver's warm start
 * carries over), in its generated precision, and writes the outputs as raw doubles to the
 * file OUT. casadi-am's `check` compares them with the symbolic model.
 * Usage: ./cam_check IN OUT
 */
#include <stdio.h>

#include "cam_io.h"
#include "cam_step.h"

int main(int argc, char **argv) {
  static cam_workspace ws;
  static casadi_real in_buf[CAM_N_IN_TOTAL], out_buf[CAM_N_OUT_TOTAL];
  static double in_d[CAM_N_IN_TOTAL], out_d[CAM_N_OUT_TOTAL];
  const casadi_real *in[CAM_N_IN];
  casadi_real *out[CAM_N_OUT];
  FILE *fin, *fout;
  int i, rc = 0;
  if (argc != 3) {
    fprintf(stderr, "usage: %s IN OUT\n", argv[0]);
    return 2;
  }
  for (i = 0; i < CAM_N_IN; ++i) in[i] = in_buf + cam_in_offset[i];
  for (i = 0; i < CAM_N_OUT; ++i) out[i] = out_buf + cam_out_offset[i];
  cam_nominal_inputs(in_buf);
  fin = fopen(argv[1], "rb");
  fout = fopen(argv[2], "wb");
  if (!fin || !fout || cam_init(&ws) != 0) return 3;
  while (fread(in_d, sizeof(double), CAM_N_IN_TOTAL, fin) == (size_t)CAM_N_IN_TOTAL) {
    for (i = 0; i < CAM_N_IN_TOTAL; ++i) in_buf[i] = (casadi_real)in_d[i];
    if (cam_step(&ws, in, out) < 0) {
      rc = 4;
      break;
    }
    for (i = 0; i < CAM_N_OUT_TOTAL; ++i) out_d[i] = (double)out_buf[i];
    if (fwrite(out_d, sizeof(double), CAM_N_OUT_TOTAL, fout) != (size_t)CAM_N_OUT_TOTAL) {
      rc = 5;
      break;
    }
  }
  cam_free(&ws);
  fclose(fin);
  if (fclose(fout) != 0) rc = 5;
  return rc;
}
