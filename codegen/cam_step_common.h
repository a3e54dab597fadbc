/* What every step's cam_step shares (hand-written; copied by the generator): the argument
 * checks before the step runs, and the generated output piece after the QP's answer x.
 * Included by the one step source a folder builds (cam_step.c, or cam_mpc.c for the MPC's
 * least-distance form), whose workspace names these fields alike.
 */
#ifndef CAM_STEP_COMMON_H
#define CAM_STEP_COMMON_H

#include "cam_step.h"

/* 0 when every pointer is there and the workspace set up, else the (negative) error; the
   inputs are then the generated pieces' arguments. */
static int cam_begin(cam_workspace *ws, const casadi_real *const *in, casadi_real *const *out,
                     unsigned long ready) {
  int i;
  if (!ws || !in || !out) return CAM_ERR_ARGUMENT;
  if (ws->ready != ready) return CAM_ERR_NOT_READY;
  for (i = 0; i < CAM_N_IN; ++i)
    if (!in[i]) return CAM_ERR_ARGUMENT;
  for (i = 0; i < CAM_N_OUT; ++i)
    if (!out[i]) return CAM_ERR_ARGUMENT;
  for (i = 0; i < CAM_N_IN; ++i) ws->arg[i] = in[i];
  return 0;
}

/* The output piece on the inputs and the answer (ws->x, ws->fallback); the status. */
static int cam_finish(cam_workspace *ws, const casadi_real *const *in, casadi_real *const *out) {
  int i;
  for (i = 0; i < CAM_N_IN; ++i) ws->arg[i] = in[i];
  ws->arg[CAM_N_IN] = ws->lb;
  ws->arg[CAM_N_IN + 1] = ws->ub;
  ws->arg[CAM_N_IN + 2] = &ws->bad;
  ws->arg[CAM_N_IN + 3] = ws->aux;
  ws->arg[CAM_N_IN + 4] = ws->x;
  ws->arg[CAM_N_IN + 5] = &ws->fallback;
  for (i = 0; i < CAM_N_OUT; ++i) ws->res[i] = out[i];
  if (CAM_FN_OUT(ws->arg, ws->res, ws->iw, ws->w, 0)) return -1;
  return (int)out[CAM_STATUS_INDEX][0];
}

#endif
