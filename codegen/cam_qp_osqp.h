/* OSQP adapter (hand-written): ADMM (without polishing, see cam_qp_osqp.c), set up on the
 * first solve's data (and again after a failed solve) and updated each call, warm started
 * from the previous primal and dual iterates. Links OSQP's static library
 * shipped in CasADi's wheel (libosqpstatic.a, headers in include/osqp). */
#ifndef CAM_QP_OSQP_H
#define CAM_QP_OSQP_H

#include <osqp/osqp.h>

#include "cam_qp.h"

struct cam_qp {
  int n, m;
  OSQPSolver *solver; /* set up by the first cam_qp_solve, on its data */
  OSQPSettings settings;
  OSQPCscMatrix P, A; /* P: upper triangle of H; A: [I; A], both dense in CSC form */
  OSQPInt *index;     /* one allocation: P's and A's column pointers and row indices */
  OSQPFloat *values;  /* one allocation: P's and A's values, q, l, u */
};

#endif
