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
};

#endif
