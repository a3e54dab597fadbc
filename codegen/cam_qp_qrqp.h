/* qrqp adapter (hand-written): CasADi's active-set QP solver, generated in double precision
 * into <name>_qrqp.c for one problem shape (CAM_QRQP_N variables, CAM_QRQP_M rows, from cam_config.h),
 * started cold (see cam_qp_qrqp.c for why). Needs nothing else; never allocates. */
#ifndef CAM_QP_QRQP_H
#define CAM_QP_QRQP_H

#include "cam_config.h"
#include "cam_qp.h"

/* In double, as the solver is generated (CasADi's casadi_int is long long). */
struct cam_qp {
  int n, m;
  double x[CAM_QRQP_N], lam_x[CAM_QRQP_N], lam_a[CAM_QRQP_M + 1], cost, empty[1];
  const double *arg[CAM_QRQP_SZ_ARG];
  double *res[CAM_QRQP_SZ_RES];
  long long iw[CAM_QRQP_SZ_IW + 1];
  double w[CAM_QRQP_SZ_W + 1];
};

#endif
