/* One control period (hand-written; copied by the generator): the generated QP data, the
 * QP solve through the adapter, the solution check and fallback, and the generated outputs.
 * See cam_step.h for the interface and the generated README for every input and output.
 */
#include "cam_step.h"

#include <math.h>
#include <string.h>

size_t cam_workspace_size(void) { return sizeof(cam_workspace); }

#if CAM_NA > 0
#define CAM_A_D(ws) (ws)->A_d
#define CAM_LBA_D(ws) (ws)->lbA_d
#define CAM_UBA_D(ws) (ws)->ubA_d
#else
#define CAM_A_D(ws) NULL
#define CAM_LBA_D(ws) NULL
#define CAM_UBA_D(ws) NULL
#endif

int cam_init(cam_workspace *ws) {
  memset(ws, 0, sizeof(*ws));
#if CAM_NA > 0
  { /* the constant row matrix, once */
    int i;
    ws->res[0] = ws->A;
    if (CAM_FN_ROWS(ws->arg, ws->res, ws->iw, ws->w, 0)) return -1;
    for (i = 0; i < CAM_NA * CAM_NX; ++i) ws->A_d[i] = (double)ws->A[i];
  }
#endif
  return cam_qp_init(&ws->qp, CAM_NX, CAM_NA, CAM_QP_TOLERANCE);
}

void cam_free(cam_workspace *ws) { cam_qp_free(&ws->qp); }

/* The answer is accepted when finite and inside [lb, ub] (and its rows inside [lbA, ubA])
   up to CAM_SOLUTION_TOLERANCE. */
static int solution_ok(cam_workspace *ws, const double *x) {
  int i;
  for (i = 0; i < CAM_NX; ++i) {
    if (!isfinite(x[i])) return 0;
    if (x[i] < (double)ws->lb[i] - CAM_SOLUTION_TOLERANCE) return 0;
    if (x[i] > (double)ws->ub[i] + CAM_SOLUTION_TOLERANCE) return 0;
  }
#if CAM_NA > 0
  {
    int j;
    for (i = 0; i < CAM_NA; ++i) {
      double r = 0;
      for (j = 0; j < CAM_NX; ++j) r += ws->A_d[i + j * CAM_NA] * x[j];
      if (r < ws->lbA_d[i] - CAM_SOLUTION_TOLERANCE) return 0;
      if (r > ws->ubA_d[i] + CAM_SOLUTION_TOLERANCE) return 0;
    }
  }
#endif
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
#if CAM_NA > 0
  ws->res[6] = ws->lbA;
  ws->res[7] = ws->ubA;
  ws->res[8] = ws->free;
  ws->res[9] = &ws->free_ok;
#endif
  if (CAM_FN_QP(ws->arg, ws->res, ws->iw, ws->w, 0)) return -1;
  ws->fallback = 0;
  ws->steps++;
  if (ws->bad != 0) { /* a non-finite input: no solve, the references are held */
    for (i = 0; i < CAM_NX; ++i) ws->x[i] = 0;
    ws->bad_inputs++;
#if CAM_NA > 0
  } else if (ws->free_ok != 0) { /* the unconstrained minimiser is feasible: the solution */
    for (i = 0; i < CAM_NX; ++i) ws->x[i] = ws->free[i];
    ws->free_steps++;
#endif
  } else {
    for (i = 0; i < CAM_NX * CAM_NX; ++i) ws->H_d[i] = (double)ws->H[i];
    for (i = 0; i < CAM_NX; ++i) {
      ws->g_d[i] = (double)ws->g[i];
      ws->lb_d[i] = (double)ws->lb[i];
      ws->ub_d[i] = (double)ws->ub[i];
    }
#if CAM_NA > 0
    for (i = 0; i < CAM_NA; ++i) {
      ws->lbA_d[i] = (double)ws->lbA[i];
      ws->ubA_d[i] = (double)ws->ubA[i];
    }
#endif
    if (cam_qp_solve(&ws->qp, ws->H_d, ws->g_d, CAM_A_D(ws), CAM_LBA_D(ws), CAM_UBA_D(ws),
                     ws->lb_d, ws->ub_d, ws->x_d, NULL, NULL) == 0 &&
        solution_ok(ws, ws->x_d)) {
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
