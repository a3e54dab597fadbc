/* The MPC step in its least-distance form (hand-written; copied by the generator; compiled
 * when cam_config.h defines CAM_MPC_LDP: the MPC on DAQP with equal weights within a part).
 *
 * The condensed QP over x = [sdot_0; ...; sdot_N-1] (6N) has a constant Hessian once the
 * arm's parts are rotated: with z = R_0 (I_N (x) U) x it is min |z|^2 / 2 + fz'z over the
 * rows [A; I] P z of the QP's rows and bounds, x = P z (casadi_am.allocation.mpc_qp). The
 * generated piece gives the gradient g, the bounds and the attitude R = R_B R_D^B; the rest
 * is built here, in loops over the constant tables of cam_mpc_tables.h, and held once:
 *
 *   fz   = P' g          the 3 x 2N layout of g, arm parts rotated by R, times L
 *   x    = P z           the 3 x 2N layout of z times L', arm parts rotated back by R'
 *   rows                 row r reads C[r] on its component's axis (a base row) or R'[axis, b]
 *                        C[r] on every axis b (an arm row), written into DAQP's own rows,
 *                        divided by the row's norm |C[r]| (the same at every attitude, so
 *                        DAQP need not normalise them at each solve)
 *   A x                  the position rows' running sums and the acceleration rows' steps
 *   free = P (-fz)       the unconstrained minimiser, taken where it meets every bound and row
 *   fallback             clip(free, lb, ub) = clip(-H^-1 g, lb, ub), the allocator's
 *
 * One DAQP workspace, sized at cam_init; cam_step does not allocate. See cam_step.h.
 */
#include "cam_step.h"

#ifdef CAM_MPC_LDP
#include <math.h>
#include <string.h>

#include "cam_mpc_tables.h"
#include "cam_step_common.h"

#define NZ (2 * CAM_MPC_N) /* stage-parts */
#define CAM_READY 0x43414d32UL /* "CAM2": the workspace holds a set-up solver */

size_t cam_workspace_size(void) { return sizeof(cam_workspace); }

void cam_free(cam_workspace *ws) {
  if (!ws) return;
  cam_qp_free(&ws->qp);
  ws->ready = 0;
}

int cam_init(cam_workspace *ws) {
  int flag;
  if (!ws) return CAM_ERR_ARGUMENT;
  if (ws->ready == CAM_READY) cam_free(ws); /* initialised before: release that first */
  memset(ws, 0, sizeof(*ws));
  flag = cam_qp_init_rows(&ws->qp, CAM_NX, CAM_NL, CAM_QP_TOLERANCE, cam_mpc_norm);
  if (flag != 0) {
    cam_free(ws);
    return flag;
  }
  ws->ready = CAM_READY;
  return 0;
}

/* R (3 x 3, column-major) entry (i, j). */
#define R_AT(R, i, j) ((double)(R)[(i) + 3 * (j)])

/* fz = P' g: column 2k of the 3 x 2N layout is stage k's base part, column 2k + 1 its arm
   part times R; fz[a + 3i] = sum_j layout[a][j] L[j][i]. */
static void gradient_z(const cam_workspace *ws, double *fz) {
  double y[3 * NZ];
  int k, a, b, i, j;
  for (k = 0; k < CAM_MPC_N; ++k)
    for (a = 0; a < 3; ++a) {
      double r = 0;
      y[a + 6 * k] = (double)ws->g[6 * k + a];
      for (b = 0; b < 3; ++b) r += R_AT(ws->R, a, b) * (double)ws->g[6 * k + 3 + b];
      y[a + 6 * k + 3] = r;
    }
  for (i = 0; i < NZ; ++i)
    for (a = 0; a < 3; ++a) {
      double s = 0;
      for (j = 0; j <= i; ++j) s += y[a + 3 * j] * cam_mpc_L[j * NZ + i]; /* L upper */
      fz[a + 3 * i] = s;
    }
}

/* x = P z: the 3 x 2N layout of z times L', then stage k's arm part times R'. */
static void from_z(const cam_workspace *ws, const double *z, double *x) {
  double y[3 * NZ];
  int k, a, b, i, j;
  for (j = 0; j < NZ; ++j)
    for (a = 0; a < 3; ++a) {
      double s = 0;
      for (i = j; i < NZ; ++i) s += z[a + 3 * i] * cam_mpc_L[j * NZ + i];
      y[a + 3 * j] = s;
    }
  for (k = 0; k < CAM_MPC_N; ++k)
    for (a = 0; a < 3; ++a) {
      double r = 0;
      x[6 * k + a] = y[a + 6 * k];
      for (b = 0; b < 3; ++b) r += R_AT(ws->R, b, a) * y[b + 6 * k + 3];
      x[6 * k + 3 + a] = r;
    }
}

/* The rows [A; I] P, each divided by its norm (cam_mpc_C is, and the norm does not change with
   the attitude: R is a rotation), into DAQP's row-major rows: every nonzero (the zeros were
   written by cam_init). */
static void write_rows(cam_workspace *ws) {
  double *M = cam_qp_rows(&ws->qp);
  int r, j, b;
  for (r = 0; r < CAM_NL; ++r) {
    const int c = cam_mpc_comp[r], axis = c % 3;
    const double *C = cam_mpc_C + r * NZ;
    double *row = M + r * CAM_NX;
    if (c < 3) {
      for (j = 0; j < NZ; ++j) row[3 * j + axis] = C[j];
    } else {
      double Rt[3];
      for (b = 0; b < 3; ++b) Rt[b] = R_AT(ws->R, b, axis); /* R'[axis][b] */
      for (j = 0; j < NZ; ++j)
        for (b = 0; b < 3; ++b) row[3 * j + b] = Rt[b] * C[j];
    }
  }
}

/* A x (CAM_NA): stage k's position rows dt x_k + rate dt sum_{j<k} x_j, then the
   acceleration rows x_k+1 - x_k. */
static void apply_rows(const double *x, double *Ax) {
  int c, k;
  for (c = 0; c < 6; ++c) {
    double sum = 0;
    for (k = 0; k < CAM_MPC_N; ++k) {
      Ax[6 * k + c] = CAM_MPC_DT * x[6 * k + c] + cam_mpc_rate[c] * CAM_MPC_DT * sum;
      sum += x[6 * k + c];
    }
  }
  for (k = 0; k + 1 < CAM_MPC_N; ++k)
    for (c = 0; c < 6; ++c) Ax[6 * CAM_MPC_N + 6 * k + c] = x[6 * (k + 1) + c] - x[6 * k + c];
}

/* Whether x is finite and within its bounds and rows, each widened by `accept`
   (0: exactly, as the minimiser is tested). */
static int within(cam_workspace *ws, const double *x, double accept) {
  int i;
  for (i = 0; i < CAM_NX; ++i)
    if (!(x[i] >= (double)ws->lb[i] - accept && x[i] <= (double)ws->ub[i] + accept)) return 0;
  apply_rows(x, ws->Ax);
  for (i = 0; i < CAM_NA; ++i)
    if (!(ws->Ax[i] >= (double)ws->l[i] - accept && ws->Ax[i] <= (double)ws->u[i] + accept))
      return 0;
  return 1;
}

/* The constrained QP: DAQP on the least-distance form, its answer checked (the backends'
   rule: CAM_SOLUTION_TOLERANCE plus CAM_ROUNDOFF per unit of the larger gradient, g's or
   fz's); 1 when accepted into ws->xs. DAQP hot started from a distant working set can stop
   "optimal" at a point outside a bound (measured on the check's flight inputs at N = 20: 0.52
   outside on a problem a cold start solves), so an answer outside by more than CAM_RETRY_GAP
   per unit of the gradient is sought once more, cold. One outside by less is round-off on
   huge data, which a cold start repeats: it falls back at once. A solver failure was retried
   cold by the adapter already. */
#define CAM_RETRY_GAP 1e-9
static int solve_constrained(cam_workspace *ws) {
  double size = 1.0, *lo = cam_qp_lower(&ws->qp), *hi = cam_qp_upper(&ws->qp);
  int i, attempt;
  for (i = 0; i < CAM_NX; ++i) /* max(1, |g|, |fz|) */
    size = fmax(size, fmax(fabs((double)ws->g[i]), fabs(ws->fz[i])));
  ws->ldp_steps++;
  write_rows(ws); /* held as they are by DAQP: the retry reads them too */
  for (attempt = 0; attempt < 2; ++attempt) {
    for (i = 0; i < CAM_NA; ++i) { /* the rows' bounds [l; lb], [u; ub], in the solver's */
      lo[i] = (double)ws->l[i];
      hi[i] = (double)ws->u[i];
    }
    for (i = 0; i < CAM_NX; ++i) {
      lo[CAM_NA + i] = (double)ws->lb[i];
      hi[CAM_NA + i] = (double)ws->ub[i];
    }
    if (cam_qp_solve_rows(&ws->qp, ws->fz, lo, hi, ws->z) != 0) return 0;
    from_z(ws, ws->z, ws->xs);
    if (within(ws, ws->xs, CAM_SOLUTION_TOLERANCE + CAM_ROUNDOFF * size)) return 1;
    if (within(ws, ws->xs, CAM_RETRY_GAP * size)) return 0;
    cam_qp_cold(&ws->qp);
  }
  return 0;
}

/* The period's x (into ws->x) from the generated data. */
static void choose(cam_workspace *ws) {
  int i;
  ws->fallback = 0;
  if (ws->bad != 0) { /* a non-finite input: no solve, the references are held */
    for (i = 0; i < CAM_NX; ++i) ws->x[i] = 0;
    ws->bad_inputs++;
    return;
  }
  gradient_z(ws, ws->fz);
  for (i = 0; i < CAM_NX; ++i) ws->z[i] = -ws->fz[i];
  from_z(ws, ws->z, ws->free); /* the unconstrained minimiser */
  if (within(ws, ws->free, 0.0)) {
    for (i = 0; i < CAM_NX; ++i) ws->x[i] = (casadi_real)ws->free[i];
    ws->free_steps++;
  } else if (solve_constrained(ws)) {
    for (i = 0; i < CAM_NX; ++i) ws->x[i] = (casadi_real)ws->xs[i];
  } else { /* the documented fallback, clip(-H^-1 g, lb, ub) */
    for (i = 0; i < CAM_NX; ++i)
      ws->x[i] = (casadi_real)fmin(fmax(ws->free[i], (double)ws->lb[i]), (double)ws->ub[i]);
    ws->fallback = 1;
    ws->fallbacks++;
  }
}

int cam_step(cam_workspace *ws, const casadi_real *const *in, casadi_real *const *out) {
  int i;
  if ((i = cam_begin(ws, in, out, CAM_READY)) != 0) return i;
  ws->res[0] = ws->g;
  ws->res[1] = ws->lb;
  ws->res[2] = ws->ub;
  ws->res[3] = &ws->bad;
  ws->res[4] = ws->aux;
  ws->res[5] = ws->l;
  ws->res[6] = ws->u;
  ws->res[7] = ws->R;
  if (CAM_FN_QP(ws->arg, ws->res, ws->iw, ws->w, 0)) return -1;
  ws->steps++;
  choose(ws);
  return cam_finish(ws, in, out);
}
#else
typedef int cam_mpc_not_built; /* another step's folder: cam_step.c is its step */
#endif
