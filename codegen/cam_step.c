/* One control period (hand-written; copied by the generator): the generated QP data, the
 * QP solve through the adapter, the solution check and fallback, and the generated outputs.
 * See cam_step.h for the interface and the generated README for every input and output.
 */
#include "cam_step.h"

#ifndef CAM_MPC_LDP /* else the step is cam_mpc.c's */
#include <math.h>
#include <string.h>

#include "cam_step_common.h"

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

#define CAM_READY 0x43414d31UL /* "CAM1": the workspace holds a set-up solver */

void cam_free(cam_workspace *ws) {
  if (!ws) return;
  cam_qp_free(&ws->qp);
  ws->ready = 0;
}

/* Everything cam_init sets up, on a zeroed workspace. */
static int init_zeroed(cam_workspace *ws) {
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

int cam_init(cam_workspace *ws) {
  int flag;
  if (!ws) return CAM_ERR_ARGUMENT;
  if (ws->ready == CAM_READY) cam_free(ws); /* initialised before: release that first */
  memset(ws, 0, sizeof(*ws));
  flag = init_zeroed(ws);
  if (flag != 0) { /* what was set up before the failure, released */
    cam_free(ws);
    return flag;
  }
  ws->ready = CAM_READY;
  return 0;
}

/* max(1, |v|_inf) of the n entries of v. */
static double size_of(const casadi_real *v, int n) {
  double m = 1.0;
  int i;
  for (i = 0; i < n; ++i)
    if (fabs((double)v[i]) > m) m = fabs((double)v[i]);
  return m;
}

/* The answer is accepted when finite and inside [lb, ub] (and its rows inside [lbA, ubA])
   up to CAM_SOLUTION_TOLERANCE plus CAM_ROUNDOFF times `size`, the largest gradient entry
   of the problem the solver was handed (at least 1): the round-off of a solve on data that
   size (the backends' rule). */
static int solution_ok(cam_workspace *ws, const double *x, double size) {
  int i;
  double accept = CAM_SOLUTION_TOLERANCE + CAM_ROUNDOFF * size;
  for (i = 0; i < CAM_NX; ++i) {
    if (!isfinite(x[i])) return 0;
    if (x[i] < (double)ws->lb[i] - accept) return 0;
    if (x[i] > (double)ws->ub[i] + accept) return 0;
  }
#if CAM_NA > 0
  {
    int j;
    for (i = 0; i < CAM_NA; ++i) {
      double r = 0;
      for (j = 0; j < CAM_NX; ++j) r += ws->A_d[i + j * CAM_NA] * x[j];
      if (r < ws->lbA_d[i] - accept) return 0;
      if (r > ws->ubA_d[i] + accept) return 0;
    }
  }
#endif
  return 1;
}

/* The bounds (and the rows' bounds) in double, for the solver and the solution check. */
static void bounds_to_double(cam_workspace *ws) {
  int i;
  for (i = 0; i < CAM_NX; ++i) {
    ws->lb_d[i] = (double)ws->lb[i];
    ws->ub_d[i] = (double)ws->ub[i];
  }
#if CAM_NA > 0
  for (i = 0; i < CAM_NA; ++i) {
    ws->lbA_d[i] = (double)ws->lbA[i];
    ws->ubA_d[i] = (double)ws->ubA[i];
  }
#endif
}

/* The documented fallback, as the Python allocator's: x = clip(-H^-1 g, lb, ub). */
static int take_fallback(cam_workspace *ws) {
  ws->arg[0] = ws->H;
  ws->arg[1] = ws->g;
  ws->arg[2] = ws->lb;
  ws->arg[3] = ws->ub;
  ws->res[0] = ws->x;
  if (CAM_FN_FALLBACK(ws->arg, ws->res, ws->iw, ws->w, 0)) return -1;
  ws->fallback = 1;
  ws->fallbacks++;
  return 0;
}


int cam_step(cam_workspace *ws, const casadi_real *const *in, casadi_real *const *out) {
  int i;
  if ((i = cam_begin(ws, in, out, CAM_READY)) != 0) return i;
  i = 0;
  ws->res[i++] = ws->H;
  ws->res[i++] = ws->g;
  ws->res[i++] = ws->lb;
  ws->res[i++] = ws->ub;
  ws->res[i++] = &ws->bad;
  ws->res[i++] = ws->aux;
#if CAM_NA > 0
  ws->res[i++] = ws->lbA;
  ws->res[i++] = ws->ubA;
  ws->res[i++] = ws->free;
  ws->res[i++] = &ws->free_ok;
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
    for (i = 0; i < CAM_NX; ++i) ws->g_d[i] = (double)ws->g[i];
    bounds_to_double(ws);
    if (cam_qp_solve(&ws->qp, ws->H_d, ws->g_d, CAM_A_D(ws), CAM_LBA_D(ws), CAM_UBA_D(ws),
                     ws->lb_d, ws->ub_d, ws->x_d, NULL, NULL) == 0 &&
        solution_ok(ws, ws->x_d, size_of(ws->g, CAM_NX))) {
      for (i = 0; i < CAM_NX; ++i) ws->x[i] = (casadi_real)ws->x_d[i];
    } else if (take_fallback(ws) < 0) {
      return -1;
    }
  }
  return cam_finish(ws, in, out);
}
#else
typedef int cam_step_not_built; /* the MPC's least-distance step: cam_mpc.c */
#endif
