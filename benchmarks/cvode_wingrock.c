/* Section V loop of bench_simulate.hand_rhs (wing rock + Theorem 2) on SUNDIALS CVODE.
 *
 * Built and loaded by benchmarks/bench_cvode_c.py (ctypes); SUNDIALS 6.x (Debian's
 * libsundials-dev). State X = (x1, x2, theta_hat1, theta_hat2, xi). One call of wr_run
 * is one whole run: CVODE (BDF, Newton, dense linear solver, the analytic Jacobian
 * wr_jac or CVODE's difference quotients) over the segments cuts[0..nseg], restarted
 * (CVodeReInit) at every cut, with the segment's sign of sin 3t held over the segment.
 */
#include <math.h>
#include <string.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

/* the numbers of the loop: p[0..1] theta nominal, then K2, LAM, DELTA, EPS, G, C */
typedef struct {
  double th1n, th2n, k2, lam, delta, eps, g, c;
  double sq; /* the sign of sin 3t on the current segment */
} wr_par;

static void par_from(wr_par *P, const double *p, double sq) {
  P->th1n = p[0]; P->th2n = p[1]; P->k2 = p[2]; P->lam = p[3];
  P->delta = p[4]; P->eps = p[5]; P->g = p[6]; P->c = p[7]; P->sq = sq;
}

static void rhs_eval(const wr_par *P, double t, const double *X, double *F) {
  double x1 = X[0], x2 = X[1], th1 = X[2], th2 = X[3], xi = X[4];
  double C = P->c, sq = P->sq;
  double theta1 = P->th1n * (1 + 0.02 * sq), theta2 = P->th2n * (1 + 0.02 * sq);
  double b = -2.0 + 0.2 * sq * cos(t);
  double mu = exp(P->lam * t);
  double z2 = x2 - C * x1;
  double pb1 = 1 + th1 + C * (th2 - C), pb2 = th2 - C;
  double kappa = P->k2 + P->lam
      + 0.5 * (P->delta * (2 + C * C + 1) + 1 / P->eps + P->eps * (pb1 * pb1 + pb2 * pb2));
  double ubar = kappa * z2;
  double u = sin(xi) * exp(xi * xi) * ubar;
  double m2 = mu * mu * z2;
  F[0] = x2;
  F[1] = theta1 * x1 + theta2 * x2 + b * u;
  F[2] = P->g * m2 * x1;
  F[3] = P->g * m2 * x2;
  F[4] = m2 * ubar;
}

/* J[i][j] = dF_i/dX_j, row-major, written out by hand from rhs_eval */
static void jac_eval(const wr_par *P, double t, const double *X, double J[5][5]) {
  double x1 = X[0], x2 = X[1], th1 = X[2], th2 = X[3], xi = X[4];
  double C = P->c, sq = P->sq, E = P->eps, G = P->g;
  double theta1 = P->th1n * (1 + 0.02 * sq), theta2 = P->th2n * (1 + 0.02 * sq);
  double b = -2.0 + 0.2 * sq * cos(t);
  double mu2 = exp(2 * P->lam * t);
  double z2 = x2 - C * x1;
  double pb1 = 1 + th1 + C * (th2 - C), pb2 = th2 - C;
  double kappa = P->k2 + P->lam
      + 0.5 * (P->delta * (2 + C * C + 1) + 1 / E + E * (pb1 * pb1 + pb2 * pb2));
  double ubar = kappa * z2;
  double ex = exp(xi * xi);
  double s = sin(xi) * ex, ds = (cos(xi) + 2 * xi * sin(xi)) * ex;
  /* d ubar / d(x1, x2, th1, th2) */
  double ub1 = -C * kappa, ub2 = kappa, ub3 = z2 * E * pb1, ub4 = z2 * E * (C * pb1 + pb2);
  double m2 = mu2 * z2;
  memset(J, 0, 25 * sizeof(double));
  J[0][1] = 1.0;
  J[1][0] = theta1 + b * s * ub1;
  J[1][1] = theta2 + b * s * ub2;
  J[1][2] = b * s * ub3;
  J[1][3] = b * s * ub4;
  J[1][4] = b * ds * ubar;
  J[2][0] = G * (-C * mu2 * x1 + m2);
  J[2][1] = G * mu2 * x1;
  J[3][0] = G * (-C * mu2) * x2;
  J[3][1] = G * (mu2 * x2 + m2);
  J[4][0] = -C * mu2 * ubar + m2 * ub1;
  J[4][1] = mu2 * ubar + m2 * ub2;
  J[4][2] = m2 * ub3;
  J[4][3] = m2 * ub4;
}

static int cv_rhs(sunrealtype t, N_Vector y, N_Vector ydot, void *ud) {
  rhs_eval((const wr_par *)ud, t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
  return 0;
}

static int cv_jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix Jm, void *ud,
                  N_Vector t1, N_Vector t2, N_Vector t3) {
  double J[5][5];
  (void)fy; (void)t1; (void)t2; (void)t3;
  jac_eval((const wr_par *)ud, t, N_VGetArrayPointer(y), J);
  for (int j = 0; j < 5; j++) {
    double *col = SUNDenseMatrix_Column(Jm, j); /* column-major */
    for (int i = 0; i < 5; i++) col[i] = J[i][j];
  }
  return 0;
}

/* for the script's checks: the right-hand side and the Jacobian (row-major) */
void wr_rhs(const double *p, double sq, double t, const double *X, double *F) {
  wr_par P;
  par_from(&P, p, sq);
  rhs_eval(&P, t, X, F);
}

void wr_jac(const double *p, double sq, double t, const double *X, double *J) {
  wr_par P;
  par_from(&P, p, sq);
  jac_eval(&P, t, X, (double(*)[5])J);
}

/* One whole run. stats: steps, RHS calls, Jacobian evaluations, linear-solver setups,
 * error-test failures, Newton iterations, Newton convergence failures, RHS calls of
 * the difference-quotient Jacobian, summed over the segments. Returns 0, or the CVODE
 * flag (< 0) of the failing call, or 1 when SUNDIALS could not allocate. */
int wr_run(const double *p, int nseg, const double *cuts, const double *signs,
           const double *X0, double rtol, double atol, int analytic_jac, long max_steps,
           double *Xout, long *stats) {
  SUNContext ctx = NULL;
  N_Vector y = NULL;
  SUNMatrix A = NULL;
  SUNLinearSolver LS = NULL;
  void *mem = NULL;
  wr_par P;
  int flag = 0;
  sunrealtype t;
  memset(stats, 0, 8 * sizeof(long));
  par_from(&P, p, signs[0]);
  if (SUNContext_Create(NULL, &ctx)) return 1;
  y = N_VNew_Serial(5, ctx);
  A = SUNDenseMatrix(5, 5, ctx);
  mem = CVodeCreate(CV_BDF, ctx);
  if (!y || !A || !mem) { flag = 1; goto done; }
  memcpy(N_VGetArrayPointer(y), X0, 5 * sizeof(double));
  LS = SUNLinSol_Dense(y, A, ctx);
  if (!LS) { flag = 1; goto done; }
  if ((flag = CVodeInit(mem, cv_rhs, cuts[0], y))) goto done;
  if ((flag = CVodeSStolerances(mem, rtol, atol))) goto done;
  if ((flag = CVodeSetUserData(mem, &P))) goto done;
  if ((flag = CVodeSetMaxNumSteps(mem, max_steps))) goto done;
  if ((flag = CVodeSetLinearSolver(mem, LS, A))) goto done;
  if (analytic_jac && (flag = CVodeSetJacFn(mem, cv_jac))) goto done;
  for (int k = 0; k < nseg; k++) {
    long v[8];
    P.sq = signs[k];
    if (k > 0 && (flag = CVodeReInit(mem, cuts[k], y))) goto done;
    if ((flag = CVodeSetStopTime(mem, cuts[k + 1]))) goto done;
    flag = CVode(mem, cuts[k + 1], y, &t, CV_NORMAL);
    if (flag < 0) goto done;
    flag = 0;
    /* CVodeReInit zeroes the counters: add up each segment's */
    CVodeGetNumSteps(mem, &v[0]);
    CVodeGetNumRhsEvals(mem, &v[1]);
    CVodeGetNumJacEvals(mem, &v[2]);
    CVodeGetNumLinSolvSetups(mem, &v[3]);
    CVodeGetNumErrTestFails(mem, &v[4]);
    CVodeGetNumNonlinSolvIters(mem, &v[5]);
    CVodeGetNumNonlinSolvConvFails(mem, &v[6]);
    CVodeGetNumLinRhsEvals(mem, &v[7]);
    for (int i = 0; i < 8; i++) stats[i] += v[i];
  }
  memcpy(Xout, N_VGetArrayPointer(y), 5 * sizeof(double));
done:
  if (mem) CVodeFree(&mem);
  if (LS) SUNLinSolFree(LS);
  if (A) SUNMatDestroy(A);
  if (y) N_VDestroy(y);
  if (ctx) SUNContext_Free(&ctx);
  return flag;
}
