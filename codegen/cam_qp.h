/* The QP-solver adapter interface of casadi-am's generated steps (hand-written).
 *
 * Solves  min 0.5 x'Hx + g'x  s.t.  lb <= x <= ub,  lbA <= A x <= ubA  for dense column-major
 * H (n x n) and A (m x n), in double precision. The adapter keeps its solver set up between
 * calls: cam_qp_init() may allocate (once), cam_qp_solve() does not, OSQP excepted: it sets
 * up, and allocates, on the first solve and on the solve after a failed one (see
 * cam_qp_osqp.c). DAQP is hot started from the previous call's working set and OSQP from its
 * primal and dual iterates; qrqp starts cold (see cam_qp_qrqp.c). Each solver's struct
 * cam_qp is declared in cam_qp_<solver>.h, so a
 * caller can allocate it statically; several can coexist (no globals).
 *
 * Duals follow the convention of casadi-am's Python backends: H x + g + A'y + z = 0, with
 * z_i > 0 where x_i is at its upper bound and z_i < 0 at its lower bound.
 */
#ifndef CAM_QP_H
#define CAM_QP_H

#include <stddef.h>

#include "cam_config.h" /* written by the generator: sizes, and the names' prefix */

#ifdef CAM_PREFIX /* every external name carries the prefix, so several steps can link */
#define CAM_CAT2(a, b) a##_##b
#define CAM_CAT(a, b) CAM_CAT2(a, b)
#define cam_qp_init CAM_CAT(CAM_PREFIX, qp_init)
#define cam_qp_solve CAM_CAT(CAM_PREFIX, qp_solve)
#define cam_qp_iterations CAM_CAT(CAM_PREFIX, qp_iterations)
#define cam_qp_free CAM_CAT(CAM_PREFIX, qp_free)
#define cam_qp_size CAM_CAT(CAM_PREFIX, qp_size)
#endif

/* Error codes of the adapters (the solvers' own negative flags pass through unchanged). */
#define CAM_QP_ERR_NOMEM (-100)     /* cam_qp_init could not allocate its workspace */
#define CAM_QP_ERR_NOT_READY (-101) /* cam_qp_solve before a successful cam_qp_init */
#define CAM_QP_ERR_SHAPE (-102)     /* a problem shape the adapter was not built for */

/* The solvers' iteration cap (the generator writes the library's setting into cam_config.h). */
#ifndef CAM_QP_MAX_ITER
#define CAM_QP_MAX_ITER 10000
#endif

typedef struct cam_qp cam_qp;

/* Set the solver up for n variables and m rows of A, with the given tolerance.
   Returns 0, or a negative number (the solver's setup failed, or out of memory). */
int cam_qp_init(cam_qp *qp, int n, int m, double tolerance);

/* Solve one QP. A, lbA, ubA may be NULL when m == 0; z and y may be NULL.
   Returns 0 when the solver reports an optimal solution (x, z, y written), else nonzero. */
int cam_qp_solve(cam_qp *qp, const double *H, const double *g, const double *A,
                 const double *lbA, const double *ubA, const double *lb, const double *ub,
                 double *x, double *z, double *y);

/* Iterations of the last solve (as the solver counts them). */
int cam_qp_iterations(const cam_qp *qp);

/* Release what cam_qp_init() allocated. */
void cam_qp_free(cam_qp *qp);

/* sizeof(cam_qp), for callers that cannot see the struct (ctypes). */
size_t cam_qp_size(void);

#endif
