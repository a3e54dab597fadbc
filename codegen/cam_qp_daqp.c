/* DAQP adapter (hand-written); see cam_qp.h and cam_qp_daqp.h.
 *
 * Set-up once with setup_daqp() (which allocates). Each solve copies the data in, marks
 * equal bounds as equality constraints, refreshes DAQP's LDP form with update_ldp() (rows
 * held normalised by the caller, cam_qp_init_rows with their norms, are not normalised
 * again: only the bounds and the gradient are refreshed), resets
 * the factorisation and re-activates the constraints of the previous working set
 * (activate_constraints), then runs daqp_solve(): no allocation, and in closed loop the
 * working set is usually already the optimal one.
 */
#include "cam_qp_daqp.h"

#include <daqp/daqp.h>
#include <daqp/utils.h>
#include <stdlib.h>
#include <string.h>

static double clip_inf(double v) {
  return v > DAQP_INF ? DAQP_INF : (v < -DAQP_INF ? -DAQP_INF : v);
}

size_t cam_qp_size(void) { return sizeof(cam_qp); }

/* The adapter's own memory for n variables and nc constraints (ms of them simple bounds),
   the workspace cleared first: `doubles` doubles of buffer and the constraints' sense flags;
   CAM_QP_ERR_NOMEM, everything released, where memory is short. */
static int take(cam_qp *qp, int n, int m, int nc, int ms, size_t doubles) {
  memset(qp, 0, sizeof(*qp));
  qp->n = n;
  qp->m = m;
  qp->buffer = (double *)calloc(doubles, sizeof(double));
  qp->sense = (int *)calloc((size_t)nc, sizeof(int));
  if (!qp->buffer || !qp->sense) {
    cam_qp_free(qp);
    return CAM_QP_ERR_NOMEM;
  }
  qp->prob.n = n;
  qp->prob.m = nc;
  qp->prob.ms = ms;
  qp->prob.sense = qp->sense;
  return 0;
}

/* Every constraint unbounded until a solve sets its bounds (the pointers set). */
static void unbounded(cam_qp *qp, int nc) {
  int i;
  for (i = 0; i < nc; ++i) {
    qp->prob.blower[i] = -DAQP_INF;
    qp->prob.bupper[i] = DAQP_INF;
  }
}

int cam_qp_init(cam_qp *qp, int n, int m, double tolerance) {
  int i, flag, nc = n + m;
  double setup_time = 0;
  if ((flag = take(qp, n, m, nc, n, (size_t)(n * n + n + m * n + 2 * nc + n + nc))) != 0)
    return flag;
  qp->prob.H = qp->buffer;
  qp->prob.f = qp->prob.H + n * n;
  qp->prob.A = m > 0 ? qp->prob.f + n : NULL;
  qp->prob.blower = qp->prob.f + n + m * n;
  qp->prob.bupper = qp->prob.blower + nc;
  qp->result.x = qp->prob.bupper + nc;
  qp->result.lam = qp->result.x + n;
  for (i = 0; i < n; ++i) qp->prob.H[i * n + i] = 1.0; /* placeholder until the first solve */
  unbounded(qp, nc);
  flag = setup_daqp(&qp->prob, &qp->work, &setup_time);
  if (flag < 0) {
    cam_qp_free(qp);
    return flag;
  }
  qp->work.settings->primal_tol = tolerance;
  qp->work.settings->iter_limit = CAM_QP_MAX_ITER;
  qp->ready = 1;
  return 0;
}

void cam_qp_cold(cam_qp *qp) {
  const int nc = qp->rows_only ? qp->m : qp->n + qp->m;
  int i;
  for (i = 0; i < nc; ++i) qp->work.sense[i] = 0; /* the equalities come back at the solve */
}

/* DAQP on the data already in qp->prob (nc constraints, hot marking `hot`): the LDP form
   refreshed, the previous working set re-activated, a failed hot start retried cold. */
static int run(cam_qp *qp, int nc, int hot, double *x, double *z, double *y) {
  const int n = qp->n, m = qp->m;
  int i, attempt, *sense = qp->work.sense;
  /* Rows held normalised (cam_qp_init_rows with their norms) are not normalised again. */
  const int rows = qp->normalised ? 0 : UPDATE_M;
  if (update_ldp((qp->rows_only ? 0 : UPDATE_Rinv) + rows + UPDATE_v + UPDATE_d, &qp->work) < 0) {
    cam_qp_cold(qp);
    return 1;
  }
  /* A hot start from a distant previous problem can make DAQP fail where a cold start
     solves (measured on the check's flight inputs: 7 of 150 MPC QPs): a failed hot start is
     retried once cold, so a solve costs at most twice the iteration limit. */
  for (attempt = 0;; ++attempt) {
    reset_daqp_workspace(&qp->work);
    activate_constraints(&qp->work);
    daqp_solve(&qp->result, &qp->work);
    if (qp->result.exitflag == EXIT_OPTIMAL) break;
    for (i = 0; i < nc; ++i) /* cold: only the equalities stay in the working set */
      sense[i] = qp->prob.blower[i] == qp->prob.bupper[i] ? ACTIVE + IMMUTABLE : 0;
    if (attempt == 1 || !hot) {
      cam_qp_cold(qp); /* start the next solve cold */
      return qp->result.exitflag == 0 ? 2 : qp->result.exitflag;
    }
  }
  memcpy(x, qp->result.x, (size_t)n * sizeof(double));
  if (z && qp->result.lam) memcpy(z, qp->result.lam, (size_t)n * sizeof(double));
  if (y && m > 0 && qp->result.lam) memcpy(y, qp->result.lam + n, (size_t)m * sizeof(double));
  return 0;
}

/* Constraint i's bounds into the problem, its working-set flag kept (the hot start) unless
   the bounds are equal (an equality: active, immutable); whether it was active. */
static int set_bounds(cam_qp *qp, int i, double lo, double hi) {
  int *sense = qp->work.sense;
  qp->prob.blower[i] = clip_inf(lo);
  qp->prob.bupper[i] = clip_inf(hi);
  if (lo == hi)
    sense[i] = ACTIVE + IMMUTABLE;
  else
    sense[i] &= ~IMMUTABLE;
  return lo != hi && (sense[i] & ACTIVE);
}

int cam_qp_solve(cam_qp *qp, const double *H, const double *g, const double *A,
                 const double *lbA, const double *ubA, const double *lb, const double *ub,
                 double *x, double *z, double *y) {
  const int n = qp->n, m = qp->m, nc = n + m;
  int i, j, hot = 0;
  if (!qp->ready || qp->rows_only) return CAM_QP_ERR_NOT_READY; /* rows: cam_qp_solve_rows */
  memcpy(qp->prob.H, H, (size_t)(n * n) * sizeof(double)); /* symmetric: either order */
  memcpy(qp->prob.f, g, (size_t)n * sizeof(double));
  for (i = 0; i < m; ++i)
    for (j = 0; j < n; ++j) qp->prob.A[i * n + j] = A[j * m + i]; /* DAQP: row-major */
  for (i = 0; i < nc; ++i)
    hot |= set_bounds(qp, i, i < n ? lb[i] : lbA[i - n], i < n ? ub[i] : ubA[i - n]);
  return run(qp, nc, hot, x, z, y);
}

int cam_qp_init_rows(cam_qp *qp, int n, int m, double tolerance, const double *norms) {
  int i, flag;
  DAQPWorkspace *w = &qp->work;
  for (i = 0; norms && i < m; ++i)
    if (!(norms[i] > 0)) return CAM_QP_ERR_SHAPE;
  /* no simple bounds: the variables are free, every constraint a row */
  if ((flag = take(qp, n, m, m, 0, (size_t)(2 * n + 2 * m))) != 0) return flag;
  qp->rows_only = 1;
  qp->prob.H = NULL; /* the identity */
  qp->prob.f = qp->buffer;
  qp->prob.blower = qp->prob.f + n;
  qp->prob.bupper = qp->prob.blower + m;
  qp->result.x = qp->prob.bupper + m;
  qp->result.lam = NULL; /* the multipliers are not asked for */
  unbounded(qp, m);
  /* setup_daqp's allocations, but for the rows: DAQP's own M is the caller's rows (written
     at cam_qp_rows(), normalised by the caller or by DAQP in place), where setup_daqp would
     copy A into an M of its own and hold the rows twice. DAQP frees them with its workspace. */
  allocate_daqp_settings(w);
  allocate_daqp_workspace(w, n, 0);
  w->m = m;
  w->ms = 0;
  w->qp = &qp->prob;
  w->Rinv = NULL;
  w->RinvD = NULL;
  w->M = (double *)calloc((size_t)(m * n), sizeof(double));
  w->scaling = (double *)malloc((size_t)m * sizeof(double));
  w->dupper = (double *)malloc((size_t)m * sizeof(double));
  w->dlower = (double *)malloc((size_t)m * sizeof(double));
  w->sense = (int *)calloc((size_t)m, sizeof(int));
  w->v = (double *)calloc((size_t)n, sizeof(double));
  qp->ready = 1; /* from here cam_qp_free releases what was taken */
  if (!w->M || !w->scaling || !w->dupper || !w->dlower || !w->sense || !w->v || !w->lam) {
    cam_qp_free(qp);
    return CAM_QP_ERR_NOMEM;
  }
  /* DAQP's row scaling: 1 / norm, applied to the bounds at each solve; with rows normalised
     by DAQP (no norms) its refresh overwrites it. */
  for (i = 0; i < m; ++i) w->scaling[i] = norms ? 1.0 / norms[i] : 1.0;
  qp->normalised = norms != NULL;
  qp->prob.A = w->M; /* DAQP's refresh copies A into M: the same memory, a no-op */
  w->settings->primal_tol = tolerance;
  w->settings->iter_limit = CAM_QP_MAX_ITER;
  return 0;
}

double *cam_qp_lower(cam_qp *qp) { return qp->prob.blower; }

double *cam_qp_upper(cam_qp *qp) { return qp->prob.bupper; }

int cam_qp_solve_rows(cam_qp *qp, const double *g, const double *lo, const double *hi,
                      double *x) {
  int i, hot = 0;
  if (!qp->ready || !qp->rows_only) return CAM_QP_ERR_NOT_READY;
  memcpy(qp->prob.f, g, (size_t)qp->n * sizeof(double));
  for (i = 0; i < qp->m; ++i) hot |= set_bounds(qp, i, lo[i], hi[i]);
  return run(qp, qp->m, hot, x, NULL, NULL);
}

int cam_qp_iterations(const cam_qp *qp) { return qp->result.iter; }

double *cam_qp_rows(cam_qp *qp) { return qp->prob.A; }

void cam_qp_free(cam_qp *qp) {
  if (qp->ready) {
    free_daqp_workspace(&qp->work);
    free_daqp_ldp(&qp->work); /* with cam_qp_init_rows, the rows too */
  }
  free(qp->buffer);
  free(qp->sense);
  qp->buffer = NULL;
  qp->sense = NULL;
  qp->ready = 0;
}
