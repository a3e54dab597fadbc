/* OSQP adapter (hand-written); see cam_qp.h and cam_qp_osqp.h.
 *
 * The box is stacked on A as identity rows (OSQP has no separate bounds). cam_qp_init()
 * allocates the dense CSC structure; the first cam_qp_solve() runs osqp_setup() on its data
 * (OSQP computes its scaling from the data it is set up with: set up on placeholder data,
 * the scaling was tuned to those), and each later solve updates the values with
 * osqp_update_data_mat() and osqp_update_data_vec() (same sparsity: a numeric
 * refactorisation only) and calls osqp_solve(), warm started from the previous iterates.
 * After a failed solve the next one sets up again: the only solves that allocate are the
 * first and those right after a failure.
 */
#include "cam_qp_osqp.h"

#include <stdlib.h>
#include <string.h>

static OSQPFloat clip_inf(double v) {
  return v > OSQP_INFTY ? OSQP_INFTY : (v < -OSQP_INFTY ? -OSQP_INFTY : (OSQPFloat)v);
}

size_t cam_qp_size(void) { return sizeof(cam_qp); }

int cam_qp_init(cam_qp *qp, int n, int m, double tolerance) {
  const int rows = n + m, nnz_p = n * (n + 1) / 2, nnz_a = rows * n;
  int i, j, k;
  OSQPFloat *q, *l, *u;
  OSQPSettings settings;
  memset(qp, 0, sizeof(*qp));
  qp->n = n;
  qp->m = m;
  qp->index = (OSQPInt *)calloc((size_t)(2 * (n + 1) + nnz_p + nnz_a), sizeof(OSQPInt));
  qp->values = (OSQPFloat *)calloc((size_t)(nnz_p + nnz_a + n + 2 * rows), sizeof(OSQPFloat));
  if (!qp->index || !qp->values) {
    cam_qp_free(qp);
    return CAM_QP_ERR_NOMEM;
  }
  {
    OSQPInt *pp = qp->index, *pi = pp + n + 1, *ap = pi + nnz_p, *ai = ap + n + 1;
    OSQPFloat *px = qp->values, *ax = px + nnz_p;
    for (j = 0, k = 0; j < n; ++j) { /* P: upper triangle, column by column */
      pp[j] = k;
      for (i = 0; i <= j; ++i, ++k) {
        pi[k] = i;
        px[k] = i == j ? 1.0 : 0.0;
      }
    }
    pp[n] = k;
    for (j = 0, k = 0; j < n; ++j) { /* A: all rows of [I; A] */
      ap[j] = k;
      for (i = 0; i < rows; ++i, ++k) {
        ai[k] = i;
        ax[k] = i == j ? 1.0 : 0.0;
      }
    }
    ap[n] = k;
    OSQPCscMatrix_set_data(&qp->P, n, n, nnz_p, px, pi, pp);
    OSQPCscMatrix_set_data(&qp->A, rows, n, nnz_a, ax, ai, ap);
  }
  q = qp->values + nnz_p + nnz_a;
  l = q + n;
  u = l + rows;
  for (i = 0; i < rows; ++i) {
    l[i] = -OSQP_INFTY;
    u[i] = OSQP_INFTY;
  }
  osqp_set_default_settings(&settings);
  settings.verbose = 0;
  settings.warm_starting = 1;
  /* No polishing: OSQP 1.x's polish allocates on every call (60 allocations per step here)
     and prints "Polishing not needed" whatever the verbosity (osqp/osqp#785). */
  settings.polishing = 0;
  /* The tolerance is absolute, as the acceptance check it is judged by: no relative part,
     and OSQP 1.x's duality-gap criterion on. */
  settings.eps_abs = tolerance;
  settings.eps_rel = 0.0;
  /* Infeasibility certificates to the same tolerance, as the model's: with OSQP's default
     1e-4 a feasible MPC QP (feasible by construction) was declared primal infeasible on 3 of
     200 random saturating steps and the step fell back where the model solves. */
  settings.eps_prim_inf = tolerance;
  settings.eps_dual_inf = tolerance;
  settings.check_dualgap = 1;
  settings.max_iter = CAM_QP_MAX_ITER;
  qp->settings = settings;
  return 0;
}

int cam_qp_solve(cam_qp *qp, const double *H, const double *g, const double *A,
                 const double *lbA, const double *ubA, const double *lb, const double *ub,
                 double *x, double *z, double *y) {
  const int n = qp->n, m = qp->m, rows = n + m, nnz_p = n * (n + 1) / 2;
  int i, j, k;
  OSQPFloat *px = qp->values, *ax = px + nnz_p, *q = ax + rows * n, *l = q + n, *u = l + rows;
  OSQPFloat *sx, *sy;
  if (!qp->values) return CAM_QP_ERR_NOT_READY;
  for (j = 0, k = 0; j < n; ++j)
    for (i = 0; i <= j; ++i) px[k++] = H[j * n + i];
  for (j = 0, k = 0; j < n; ++j) {
    for (i = 0; i < n; ++i) ax[k++] = i == j ? 1.0 : 0.0;
    for (i = 0; i < m; ++i) ax[k++] = A[j * m + i];
  }
  for (i = 0; i < n; ++i) {
    q[i] = g[i];
    l[i] = clip_inf(lb[i]);
    u[i] = clip_inf(ub[i]);
  }
  for (i = 0; i < m; ++i) {
    l[n + i] = clip_inf(lbA[i]);
    u[n + i] = clip_inf(ubA[i]);
  }
  if (!qp->solver) { /* the first solve: set up on these data (OSQP scales them here) */
    if (osqp_setup(&qp->solver, &qp->P, q, &qp->A, l, u, rows, n, &qp->settings) != 0) {
      qp->solver = NULL;
      return 1;
    }
  } else {
    if (osqp_update_data_mat(qp->solver, px, NULL, nnz_p, ax, NULL, rows * n) != 0) return 1;
    if (osqp_update_data_vec(qp->solver, q, l, u) != 0) return 1;
  }
  osqp_solve(qp->solver);
  if (qp->solver->info->status_val != OSQP_SOLVED) {
    /* A failed solve's state (its iterates, its rho) made the next QPs fail where a fresh
       set-up solves them (13 of 40 at the tilt limit after a failed one, even cold and at
       the default rho): the next solve sets up again, on its own data. */
    osqp_cleanup(qp->solver);
    qp->solver = NULL;
    return 2;
  }
  sx = qp->solver->solution->x;
  sy = qp->solver->solution->y;
  for (i = 0; i < n; ++i) x[i] = sx[i];
  if (z)
    for (i = 0; i < n; ++i) z[i] = sy[i];
  if (y)
    for (i = 0; i < m; ++i) y[i] = sy[n + i];
  return 0;
}

int cam_qp_iterations(const cam_qp *qp) {
  return qp->solver ? (int)qp->solver->info->iter : 0;
}

void cam_qp_free(cam_qp *qp) {
  if (qp->solver) osqp_cleanup(qp->solver);
  free(qp->index);
  free(qp->values);
  qp->solver = NULL;
  qp->index = NULL;
  qp->values = NULL;
}
