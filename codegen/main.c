/* Embedding example (hand-written; copied by the generator): the step called as an onboard
 * loop calls it every period, with a statically allocated workspace. Here: one call at the
 * nominal inputs (hover, arm at the centre of its box), then the outputs printed. The
 * generated README lists every input and output with its units, order and size.
 */
#include <stdio.h>
#ifdef CAM_MCU /* the microcontroller build (make mcu): newlib reports its heap */
#include <malloc.h>
#endif

#include "cam_io.h"
#include "cam_step.h"

int main(void) {
  /* Everything the step keeps is in here; with qrqp nothing else, with daqp and osqp cam_init
   * also allocates the solver's workspace once (printed as heap_bytes on the MCU). */
  static cam_workspace ws;
  static casadi_real in_buf[CAM_N_IN_TOTAL], out_buf[CAM_N_OUT_TOTAL];
  const casadi_real *in[CAM_N_IN];
  casadi_real *out[CAM_N_OUT];
  int i, j, status;
#ifdef CAM_MCU
  int heap = mallinfo().uordblks;
#endif
  for (i = 0; i < CAM_N_IN; ++i) in[i] = in_buf + cam_in_offset[i];
  for (i = 0; i < CAM_N_OUT; ++i) out[i] = out_buf + cam_out_offset[i];
  cam_nominal_inputs(in_buf);
  if (cam_init(&ws) != 0) {
    fprintf(stderr, "cam_init failed\n");
    return 1;
  }
#ifdef CAM_MCU
  heap = mallinfo().uordblks - heap;
#endif
  status = cam_step(&ws, in, out);
  cam_free(&ws);
  printf("status %d\n", status);
  for (i = 0; i < CAM_N_OUT; ++i) {
    printf("%s:", cam_out_name[i]);
    for (j = cam_out_offset[i]; j < cam_out_offset[i + 1]; ++j) printf(" %.9g", (double)out_buf[j]);
    printf("\n");
  }
  printf("workspace_bytes %lu\n", (unsigned long)sizeof(ws));
#ifdef CAM_MCU
  printf("heap_bytes %d\n", heap);
#endif
  return status < 0 ? 1 : 0;
}
