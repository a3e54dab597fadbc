/* The public interface of a generated casadi-am step (hand-written; copied by the generator).
 *
 *   static cam_workspace ws;           // statically allocated: sizes are compile-time
 *   cam_init(&ws);                     // once: sets the QP solver up (osqp, daqp allocate here)
 *   status = cam_step(&ws, in, out);   // every period: never allocates (osqp: but the first
 *                                      // step, and the step after a failed solve)
 *   cam_free(&ws);
 *
 * The workspace starts zeroed (static, or memset), or as an earlier cam_init or cam_free
 * left it: a second cam_init releases what the first one took, and a cam_init that fails
 * part-way releases what it took before it returns its (negative) error.
 *
 * in[i] points to input i and out[i] to output i (dense, column-major, in the order and
 * sizes the generated README lists). The step is a function of its inputs: the states
 * (s, sdot_prev and, for the controller, z_int and eso) go in and their next values come out. The
 * workspace holds only scratch memory and the QP solver's warm start (its working set or
 * iterates), which changes the answer by no more than the solver's tolerance.
 *
 * Returns the status (also written to the output "status"): 0 success; 1 a non-finite
 * input or an attitude R_B that is not a rotation (|R_B' R_B - I| > 1e-4 in an entry), the
 * references are held; 2 the QP solution failed its check (solver failure, not
 * finite, or outside its bounds by more than CAM_SOLUTION_TOLERANCE + CAM_ROUNDOFF
 * max(1, |g|_inf)), the documented
 * fallback clip(-H^-1 g, lb, ub) was used. Negative, an error: CAM_ERR_ARGUMENT (a NULL
 * workspace, input or output pointer) and CAM_ERR_NOT_READY (no successful cam_init), found
 * before the step runs, which then writes nothing; -1 an internal error (not expected).
 *
 * With CAM_PREFIX defined (cam_config.h), every name below is <prefix>_<name>.
 */
#ifndef CAM_STEP_H
#define CAM_STEP_H

#include "cam_config.h"
#include CAM_CASADI_HEADER
#include CAM_QP_HEADER

#ifdef CAM_PREFIX
#define cam_workspace CAM_CAT(CAM_PREFIX, workspace)
#define cam_init CAM_CAT(CAM_PREFIX, init)
#define cam_step CAM_CAT(CAM_PREFIX, step)
#define cam_free CAM_CAT(CAM_PREFIX, free)
#define cam_workspace_size CAM_CAT(CAM_PREFIX, workspace_size)
#endif

#define CAM_ERR_ARGUMENT (-110)  /* a NULL pointer where the step needs memory */
#define CAM_ERR_NOT_READY (-111) /* cam_step before a successful cam_init */

/* Counters count modulo 2^(bits of unsigned long): they wrap, defined, after 2^32 steps on a
   32-bit part (50 days at 1 kHz); a signed counter's overflow would be undefined behaviour. */
typedef unsigned long cam_counter;

#ifdef CAM_MPC_LDP /* the MPC in its least-distance form (cam_mpc.c): its data held once */
typedef struct {
  cam_qp qp; /* DAQP, its rows [A; I] P in its own M, and its warm start */
  casadi_real g[CAM_NX], lb[CAM_NX], ub[CAM_NX], bad, aux[CAM_N_AUX], l[CAM_NA], u[CAM_NA];
  casadi_real R[9], x[CAM_NX], fallback; /* R = R_B R_D^B, a rotation */
  double fz[CAM_NX], z[CAM_NX], free[CAM_NX], xs[CAM_NX], Ax[CAM_NA];
  const casadi_real *arg[CAM_SZ_ARG];
  casadi_real *res[CAM_SZ_RES];
  casadi_int iw[CAM_SZ_IW + 1];
  casadi_real w[CAM_SZ_W + 1];
  cam_counter steps, bad_inputs, fallbacks; /* counters since cam_init */
  cam_counter free_steps; /* steps whose unconstrained minimiser was the solution (no solve) */
  cam_counter ldp_steps;  /* steps solved in the least-distance form */
  unsigned long ready;    /* CAM_READY after a successful cam_init, 0 after cam_free */
} cam_workspace;
#else
typedef struct {
  cam_qp qp; /* the solver and its warm start */
  casadi_real H[CAM_NX * CAM_NX], g[CAM_NX], lb[CAM_NX], ub[CAM_NX], bad, aux[CAM_N_AUX];
  casadi_real x[CAM_NX], fallback;
  double H_d[CAM_NX * CAM_NX], g_d[CAM_NX], lb_d[CAM_NX], ub_d[CAM_NX], x_d[CAM_NX];
#if CAM_NA > 0 /* a QP with rows (the MPC): A constant, set by cam_init */
  casadi_real A[CAM_NA * CAM_NX], lbA[CAM_NA], ubA[CAM_NA], free[CAM_NX], free_ok;
  double A_d[CAM_NA * CAM_NX], lbA_d[CAM_NA], ubA_d[CAM_NA];
  cam_counter free_steps; /* steps whose unconstrained minimiser was the solution (no solve) */
#endif
  const casadi_real *arg[CAM_SZ_ARG];
  casadi_real *res[CAM_SZ_RES];
  casadi_int iw[CAM_SZ_IW + 1];
  casadi_real w[CAM_SZ_W + 1];
  cam_counter steps, bad_inputs, fallbacks; /* counters since cam_init */
  unsigned long ready; /* CAM_READY after a successful cam_init, 0 after cam_free */
} cam_workspace;
#endif

int cam_init(cam_workspace *ws);
int cam_step(cam_workspace *ws, const casadi_real *const *in, casadi_real *const *out);
void cam_free(cam_workspace *ws);
size_t cam_workspace_size(void);

#endif
