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
  int least_distance; /* cam_qp_least_distance(): H = I for good, rows written in place */
};

#ifdef CAM_PREFIX
#define cam_qp_least_distance CAM_CAT(CAM_PREFIX, qp_least_distance)
#define cam_qp_rows CAM_CAT(CAM_PREFIX, qp_rows)
#endif

/* From now on the problems are least-distance ones: H is the identity cam_qp_init set up
   (cam_qp_solve's H is not read, nothing is factorised again: pass H = NULL) and the rows
   are written by the caller into cam_qp_rows() (pass A = NULL to cam_qp_solve). */
void cam_qp_least_distance(cam_qp *qp);

/* The solver's own row-major (m x n) copy of A, zero after cam_qp_init. */
double *cam_qp_rows(cam_qp *qp);

#endif
