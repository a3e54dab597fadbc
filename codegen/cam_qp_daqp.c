/* DAQP adapter (hand-written); see cam_qp.h and cam_qp_daqp.h.
 *
 * Set-up once with setup_daqp() (which allocates). Each solve copies the data in, marks
 * equal bounds as equality constraints, refreshes DAQP's LDP form with update_ldp(), resets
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

int cam_qp_init(cam_qp *qp, int n, int m, double tolerance) {
  int i, flag, nc = n + m;
  size_t len = (size_t)(n * n + n + m * n + 2 * nc + n + nc);
  double setup_time = 0;
  memset(qp, 0, sizeof(*qp));
  qp->n = n;
  qp->m = m;
  qp->buffer = (double *)calloc(len, sizeof(double));
  qp->sense = (int *)calloc((size_t)nc, sizeof(int));
  if (!qp->buffer || !qp->sense) {
    cam_qp_free(qp);
    return CAM_QP_ERR_NOMEM;
  }
  qp->prob.n = n;
  qp->prob.m = nc;
  qp->prob.ms = n;
  qp->prob.H = qp->buffer;
  qp->prob.f = qp->prob.H + n * n;
  qp->prob.A = m > 0 ? qp->prob.f + n : NULL;
  qp->prob.blower = qp->prob.f + n + m * n;
  qp->prob.bupper = qp->prob.blower + nc;
  qp->prob.sense = qp->sense;
  qp->result.x = qp->prob.bupper + nc;
  qp->result.lam = qp->result.x + n;
  for (i = 0; i < n; ++i) qp->prob.H[i * n + i] = 1.0; /* placeholder until the first solve */
  for (i = 0; i < nc; ++i) {
    qp->prob.blower[i] = -DAQP_INF;
    qp->prob.bupper[i] = DAQP_INF;
  }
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

int cam_qp_solve(cam_qp *qp, const double *H, const double *g, const double *A,
                 const double *lbA, const double *ubA, const double *lb, const double *ub,
                 double *x, double *z, double *y) {
  const int n = qp->n, m = qp->m, nc = n + m;
  int i, j, attempt, hot = 0, *sense = qp->work.sense;
  if (!qp->ready) return CAM_QP_ERR_NOT_READY;
  if (!qp->least_distance) /* symmetric: either order */
    memcpy(qp->prob.H, H, (size_t)(n * n) * sizeof(double));
  memcpy(qp->prob.f, g, (size_t)n * sizeof(double));
  if (!qp->least_distance) /* else the caller wrote them into cam_qp_rows() */
    for (i = 0; i < m; ++i)
      for (j = 0; j < n; ++j) qp->prob.A[i * n + j] = A[j * m + i]; /* DAQP: row-major */
  for (i = 0; i < nc; ++i) {
    double lo = i < n ? lb[i] : lbA[i - n], hi = i < n ? ub[i] : ubA[i - n];
    qp->prob.blower[i] = clip_inf(lo);
    qp->prob.bupper[i] = clip_inf(hi);
    /* Equal bounds are an equality (active, immutable); otherwise keep the previous
       working-set flags, which are the hot start. */
    if (lo == hi)
      sense[i] = ACTIVE + IMMUTABLE;
    else
      sense[i] &= ~IMMUTABLE;
    if (lo != hi && (sense[i] & ACTIVE)) hot = 1;
  }
  if (update_ldp((qp->least_distance ? 0 : UPDATE_Rinv) + UPDATE_M + UPDATE_v + UPDATE_d,
                 &qp->work) < 0) {
    for (i = 0; i < nc; ++i) sense[i] = 0;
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
      for (i = 0; i < nc; ++i) sense[i] = 0; /* start the next solve cold */
      return qp->result.exitflag == 0 ? 2 : qp->result.exitflag;
    }
  }
  memcpy(x, qp->result.x, (size_t)n * sizeof(double));
  if (z) memcpy(z, qp->result.lam, (size_t)n * sizeof(double));
  if (y && m > 0) memcpy(y, qp->result.lam + n, (size_t)m * sizeof(double));
  return 0;
}

int cam_qp_iterations(const cam_qp *qp) { return qp->result.iter; }

void cam_qp_least_distance(cam_qp *qp) { qp->least_distance = 1; }

double *cam_qp_rows(cam_qp *qp) { return qp->prob.A; }

void cam_qp_free(cam_qp *qp) {
  if (qp->ready) {
    free_daqp_workspace(&qp->work);
    free_daqp_ldp(&qp->work);
  }
  free(qp->buffer);
  free(qp->sense);
  qp->buffer = NULL;
  qp->sense = NULL;
  qp->ready = 0;
}
