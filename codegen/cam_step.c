/* One control period (hand-written; copied by the generator): the generated QP data, the
 * QP solve through the adapter, the solution check and fallback, and the generated outputs.
 * See cam_step.h for the interface and the generated README for every input and output.
 */
#include "cam_step.h"

#include <math.h>
#include <string.h>

size_t cam_workspace_size(void) { return sizeof(cam_workspace); }

int cam_init(cam_workspace *ws) {
  memset(ws, 0, sizeof(*ws));
  return cam_qp_init(&ws->qp, CAM_NX, 0, CAM_QP_TOLERANCE);
}

void cam_free(cam_workspace *ws) { cam_qp_free(&ws->qp); }

/* The answer is accepted when finite and inside [lb, ub] up to CAM_SOLUTION_TOLERANCE. */
static int solution_ok(const double *x, const casadi_real *lb, const casadi_real *ub) {
  int i;
  for (i = 0; i < CAM_NX; ++i) {
    if (!isfinite(x[i])) return 0;
    if (x[i] < (double)lb[i] - CAM_SOLUTION_TOLERANCE) return 0;
    if (x[i] > (double)ub[i] + CAM_SOLUTION_TOLERANCE) return 0;
  }
  return 1;
}

int cam_step(cam_workspace *ws, const casadi_real *const *in, casadi_real *const *out) {
  int i;
  for (i = 0; i < CAM_N_IN; ++i) ws->arg[i] = in[i];
  ws->res[0] = ws->H;
  ws->res[1] = ws->g;
  ws->res[2] = ws->lb;
  ws->res[3] = ws->ub;
  ws->res[4] = &ws->bad;
  ws->res[5] = ws->aux;
  if (CAM_FN_QP(ws->arg, ws->res, ws->iw, ws->w, 0)) return -1;
  ws->fallback = 0;
  ws->steps++;
  if (ws->bad != 0) { /* a non-finite input: no solve, the references are held */
    for (i = 0; i < CAM_NX; ++i) ws->x[i] = 0;
    ws->bad_inputs++;
  } else {
    for (i = 0; i < CAM_NX * CAM_NX; ++i) ws->H_d[i] = (double)ws->H[i];
    for (i = 0; i < CAM_NX; ++i) {
      ws->g_d[i] = (double)ws->g[i];
      ws->lb_d[i] = (double)ws->lb[i];
      ws->ub_d[i] = (double)ws->ub[i];
    }
    if (cam_qp_solve(&ws->qp, ws->H_d, ws->g_d, NULL, NULL, NULL, ws->lb_d, ws->ub_d, ws->x_d,
                     NULL, NULL) == 0 &&
        solution_ok(ws->x_d, ws->lb, ws->ub)) {
      for (i = 0; i < CAM_NX; ++i) ws->x[i] = (casadi_real)ws->x_d[i];
    } else { /* the documented fallback, as the Python allocator's */
      ws->arg[0] = ws->H;
      ws->arg[1] = ws->g;
      ws->arg[2] = ws->lb;
      ws->arg[3] = ws->ub;
      ws->res[0] = ws->x;
      if (CAM_FN_FALLBACK(ws->arg, ws->res, ws->iw, ws->w, 0)) return -1;
      ws->fallback = 1;
      ws->fallbacks++;
    }
  }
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
