/* DAQP adapter (hand-written): a dual active-set method, hot started from the working set of
 * the previous solve. Links DAQP's static library shipped in CasADi's wheel (libdaqpstat.a,
 * headers in include/daqp). */
#ifndef CAM_QP_DAQP_H
#define CAM_QP_DAQP_H

#include <daqp/api.h>

#include "cam_qp.h"

struct cam_qp {
  int n, m;
  DAQPProblem prob;
  DAQPWorkspace work;
  DAQPResult result;
  double *buffer; /* one allocation: H, f, A (row-major), blower, bupper, x, lam */
  int *sense;
  int ready;
  int rows_only; /* cam_qp_init_rows(): H = I, no simple bounds, the rows DAQP's own M */
  int normalised; /* cam_qp_init_rows() with the rows' norms: the caller writes unit rows */
};

#ifdef CAM_PREFIX
#define cam_qp_rows CAM_CAT(CAM_PREFIX, qp_rows)
#define cam_qp_init_rows CAM_CAT(CAM_PREFIX, qp_init_rows)
#define cam_qp_solve_rows CAM_CAT(CAM_PREFIX, qp_solve_rows)
#define cam_qp_lower CAM_CAT(CAM_PREFIX, qp_lower)
#define cam_qp_upper CAM_CAT(CAM_PREFIX, qp_upper)
#define cam_qp_cold CAM_CAT(CAM_PREFIX, qp_cold)
#endif

/* The solver's own row-major (m x n) rows: after cam_qp_init_rows, DAQP's M, zero until the
   caller writes them (after cam_qp_init, cam_qp_solve writes its A there itself). */
double *cam_qp_rows(cam_qp *qp);

/* A least-distance problem with m rows and no bounds on its n variables, min |x|^2 / 2 +
   g'x s.t. lo <= A x <= hi, its rows held once: in DAQP's own M, which the caller writes
   (row-major, at cam_qp_rows(); the zeros stay). `norms` (m, each > 0), where the rows'
   Euclidean norms are the same at every solve: the caller writes each row divided by its norm
   (DAQP's normalised form) and the bounds as they are, and no solve normalises the rows again.
   NULL: the caller writes the rows themselves, every nonzero before each solve, as DAQP
   normalises them in place. Allocates (once) the rows and DAQP's workspace: m n + (n + 1)
   (n + 2) / 2 + about 9 n + 6 m doubles; CAM_QP_ERR_SHAPE for a norm that is not positive. */
int cam_qp_init_rows(cam_qp *qp, int n, int m, double tolerance, const double *norms);

/* The solver's own arrays of the rows' lower and upper bounds (m each): a caller may fill
   them and pass them to cam_qp_solve_rows, which then reads them in place. */
double *cam_qp_lower(cam_qp *qp);
double *cam_qp_upper(cam_qp *qp);

/* Solve the problem of cam_qp_init_rows, hot started from the previous working set; 0 on
   success (x written), as cam_qp_solve otherwise. */
int cam_qp_solve_rows(cam_qp *qp, const double *g, const double *lo, const double *hi,
                      double *x);

/* Forget the working set: the next solve starts cold. */
void cam_qp_cold(cam_qp *qp);

#endif
