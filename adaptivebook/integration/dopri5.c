/* adaptivebook's native integrator: an explicit Dormand-Prince 5(4) pair with
 * I-control of the step, driving the loop's right-hand side generated as C from
 * its CasADi graph (the function ab_rhs above this text, with AB_NY, AB_NERR and
 * AB_NP defined before it). Written for adaptivebook; see native.py.
 *
 * State: y = (loop states and dissipation integrands: the first AB_NERR entries,
 * under error control; then the total-variation integrands, AB_NY - AB_NERR
 * entries, integrated by the same weights, reset to 0 at every segment start).
 * ab_rhs(t, y[0:AB_NERR], p) -> (dy[0:AB_NY], u).
 *
 * ab_run integrates one run over its segments [cuts[k], cuts[k+1]] (restarted at
 * every cut: the signals jump there) with no call back to Python; the steps run free
 * inside a segment and the output times between their ends are interpolated by the
 * method's continuous extension (u evaluated there by the generated ab_u).
 * ab_batch runs many runs one after another; ab_refine finds the true peaks of a run
 * (refinements that land a step on every sub-sample).
 *
 * Return codes: 0 done; 1 step budget spent; 2 a non-finite derivative;
 * 3 step size below the resolution of t; 4 the generated function failed;
 * 5 stiffness detected (h * |lambda| beyond the method's stability boundary for
 *   AB_STIFF_STEPS accepted steps, and more than AB_STIFF_COST steps per sample spent);
 * 6 more refined samples than the buffer given.
 * where = (t, h, segment).
 */
#include <math.h>
#include <stdlib.h>

/* the four entry points are the library's only exported symbols: the generated functions
 * above are hidden (native.py defines CASADI_SYMBOL_EXPORT empty and compiles with
 * -fvisibility=hidden), so the compiler may inline them into the steps (an exported
 * function may be interposed by another library: gcc calls it through the PLT) */
#if defined(_WIN32) || defined(__CYGWIN__)
#define AB_EXPORT __declspec(dllexport)
#elif defined(__GNUC__)
#define AB_EXPORT __attribute__((visibility("default")))
#else
#define AB_EXPORT
#endif

#define AB_STIFF_STEPS 15
/* a stiff run is handed on only once it costs more than this many steps per sample: a
 * decaying tail whose steps sit at the stability edge but near the sample spacing is
 * cheaper here than anywhere else */
#define AB_STIFF_COST 4

typedef struct {
  const casadi_real *arg[8];
  casadi_real *res[8];
  casadi_int *iw;
  casadi_real *w;
  const double *p;
  long nfev;
} ab_ctx;

static int ab_eval(ab_ctx *c, double t, const double *y, double *dy, double *u) {
  int i;
  c->arg[0] = &t;
  c->arg[1] = y;
  c->arg[2] = c->p;
  c->res[0] = dy;
  c->res[1] = u;
  c->nfev++;
  if (ab_rhs(c->arg, c->res, c->iw, c->w, 0)) return 4;
  for (i = 0; i < AB_NY; i++)
    if (!isfinite(dy[i])) return 2;
  return 0;
}

/* u alone at (t, y): the generated ab_u, at an interpolated sample */
static int ab_u_at(ab_ctx *c, double t, const double *y, double *u) {
  c->arg[0] = &t;
  c->arg[1] = y;
  c->arg[2] = c->p;
  c->res[0] = u;
  if (ab_u(c->arg, c->res, c->iw, c->w, 0)) return 4;
  return isfinite(*u) ? 0 : 2;
}

/* the Dormand-Prince 5(4) tableau (c, a, the 5th-order weights b = a7, error e = b - b*) */
static const double C2 = 1.0 / 5, C3 = 3.0 / 10, C4 = 4.0 / 5, C5 = 8.0 / 9;
static const double A21 = 1.0 / 5;
static const double A31 = 3.0 / 40, A32 = 9.0 / 40;
static const double A41 = 44.0 / 45, A42 = -56.0 / 15, A43 = 32.0 / 9;
static const double A51 = 19372.0 / 6561, A52 = -25360.0 / 2187, A53 = 64448.0 / 6561,
                    A54 = -212.0 / 729;
static const double A61 = 9017.0 / 3168, A62 = -355.0 / 33, A63 = 46732.0 / 5247,
                    A64 = 49.0 / 176, A65 = -5103.0 / 18656;
static const double B1 = 35.0 / 384, B3 = 500.0 / 1113, B4 = 125.0 / 192, B5 = -2187.0 / 6784,
                    B6 = 11.0 / 84;
static const double E1 = 71.0 / 57600, E3 = -71.0 / 16695, E4 = 71.0 / 1920,
                    E5 = -17253.0 / 339200, E6 = 22.0 / 525, E7 = -1.0 / 40;

static double ab_scale(double a, double b, double rtol, double atol) {
  double m = fabs(a) > fabs(b) ? fabs(a) : fabs(b);
  return atol + rtol * m;
}

/* a first step from the local behaviour of the solution (two evaluations) */
static int ab_first_step(ab_ctx *c, double t, const double *y, const double *f0, double span,
                         double rtol, double atol, double *h_out) {
  double y1[AB_NERR], f1[AB_NY], u1, d0 = 0, d1 = 0, d2 = 0, h0, h1, m;
  int i, rc;
  for (i = 0; i < AB_NERR; i++) {
    double sc = atol + rtol * fabs(y[i]);
    d0 += (y[i] / sc) * (y[i] / sc);
    d1 += (f0[i] / sc) * (f0[i] / sc);
  }
  d0 = sqrt(d0 / AB_NERR);
  d1 = sqrt(d1 / AB_NERR);
  h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
  if (h0 > span) h0 = span;
  for (i = 0; i < AB_NERR; i++) y1[i] = y[i] + h0 * f0[i];
  rc = ab_eval(c, t + h0, y1, f1, &u1);
  if (rc) { *h_out = h0 * 1e-3; return 0; } /* let the step control find its way */
  for (i = 0; i < AB_NERR; i++) {
    double sc = atol + rtol * fabs(y[i]);
    double q = (f1[i] - f0[i]) / sc;
    d2 += q * q;
  }
  d2 = sqrt(d2 / AB_NERR) / h0;
  m = d1 > d2 ? d1 : d2;
  h1 = m <= 1e-15 ? fmax(1e-6, h0 * 1e-3) : pow(0.01 / m, 0.2);
  *h_out = fmin(100 * h0, h1);
  if (*h_out > span) *h_out = span;
  return 0;
}

/* Dormand-Prince's continuous extension (Hairer, Norsett and Wanner, II.6): order 4
 * between the ends of a step, from its stages; y(t + theta h) for one component */
static const double D1 = -12715105075.0 / 11282082432, D3 = 87487479700.0 / 32700410799,
                    D4 = -10690763975.0 / 1880347072, D5 = 701980252875.0 / 199316789632,
                    D6 = -1453857185.0 / 822651844, D7 = 69997945.0 / 29380423;

/* the tracked signals' magnitudes at one output row: |u|, then |x_i| */
static void ab_vals(const double *yrow, double u, double *v) {
  int i;
  v[0] = fabs(u);
  for (i = 0; i < AB_NX; i++) v[1 + i] = fabs(yrow[i]);
}

/* one segment [t, tend] from y (AB_NY entries; its TV entries are reset here) onto the n
 * sorted output times tout (the last one tend). dense = 1: steps run free to tend and
 * the samples inside a step are interpolated (u evaluated there); dense = 0: every step
 * lands on the next output time. Row j of Yout holds the states and integrals at tout[j]
 * and, in its TV entries, an upper bound of the integrated |u'|, |x_i'| over
 * (tout[j-1], tout[j]] (row 0: since t): the TV of the whole steps that cover it.
 * st = (rhs calls, steps, rejected) added to. */
static int ab_segment(ab_ctx *c, double t, double tend, double *y, int n, const double *tout,
                      int dense, double rtol, double atol, long max_steps, double *Yout,
                      double *Uout, long *st, double *where) {
  double yn[AB_NY], ys[AB_NERR], k1[AB_NY], k2[AB_NY], k3[AB_NY], k4[AB_NY], k5[AB_NY],
      k6[AB_NY], k7[AB_NY], lo_prev[AB_NY], u, un, us, h, hmax = tend - t;
  long steps = 0, rejects = 0, nfev0 = c->nfev;
  int i, j = 0, rc = 0, last_rejected = 0, stiff = 0, calm = 0;
  for (i = AB_NERR; i < AB_NY; i++) y[i] = lo_prev[i] = 0.0;
  if ((rc = ab_eval(c, t, y, k1, &u))) goto out;
  ab_first_step(c, t, y, k1, hmax, rtol, atol, &h);
  while (j < n) {
    double target = dense ? tend : tout[j], h_try = h, err = 0.0, fac, tnew;
    int hit = 0;
    if (tout[j] <= t + 1e-13 * fabs(t)) { /* an output time at the current step end */
      double *row = Yout + (long)j * AB_NY;
      for (i = 0; i < AB_NERR; i++) row[i] = y[i];
      for (i = AB_NERR; i < AB_NY; i++) { row[i] = y[i] - lo_prev[i]; lo_prev[i] = y[i]; }
      Uout[j] = u;
      j++;
      continue;
    }
    if (t + h_try >= target - 1e-13 * fabs(target)) { h_try = target - t; hit = 1; }
    else if (t + 1.5 * h_try > target) h_try = 0.5 * (target - t); /* no sliver step next */
    for (i = 0; i < AB_NERR; i++) ys[i] = y[i] + h_try * A21 * k1[i];
    if ((rc = ab_eval(c, t + C2 * h_try, ys, k2, &us))) goto out;
    for (i = 0; i < AB_NERR; i++) ys[i] = y[i] + h_try * (A31 * k1[i] + A32 * k2[i]);
    if ((rc = ab_eval(c, t + C3 * h_try, ys, k3, &us))) goto out;
    for (i = 0; i < AB_NERR; i++)
      ys[i] = y[i] + h_try * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
    if ((rc = ab_eval(c, t + C4 * h_try, ys, k4, &us))) goto out;
    for (i = 0; i < AB_NERR; i++)
      ys[i] = y[i] + h_try * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
    if ((rc = ab_eval(c, t + C5 * h_try, ys, k5, &us))) goto out;
    for (i = 0; i < AB_NERR; i++)
      ys[i] = y[i] + h_try * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] +
                              A65 * k5[i]);
    if ((rc = ab_eval(c, t + h_try, ys, k6, &us))) goto out;
    for (i = 0; i < AB_NY; i++)
      yn[i] = y[i] + h_try * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
    if ((rc = ab_eval(c, t + h_try, yn, k7, &un))) goto out;
    for (i = 0; i < AB_NERR; i++) {
      double e = h_try * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] +
                          E7 * k7[i]);
      double q = fabs(e) / ab_scale(y[i], yn[i], rtol, atol);
      if (q > err) err = q;
    }
    if (!isfinite(err)) { rc = 2; goto out; }
    if (err <= 1.0) {
      double num = 0.0, den = 0.0;
      for (i = 0; i < AB_NERR; i++) {
        double a = k7[i] - k6[i], b = yn[i] - ys[i];
        num += a * a;
        den += b * b;
      }
      /* h |lambda| ~ h |k7 - k6| / |yn - ys|: both are at t + h, 3.3 the stability edge */
      if (den > 0 && h_try * sqrt(num / den) > 3.25) {
        calm = 0;
        /* stiff and costly: more steps than AB_STIFF_COST per sample (and 200) spent */
        if (++stiff >= AB_STIFF_STEPS && steps + rejects > AB_STIFF_COST * n + 200) {
          rc = 5;
          h = h_try;
          goto out;
        }
      } else if (++calm >= 6) stiff = 0;
      tnew = hit ? target : t + h_try;
      /* the output times strictly inside the step: interpolated, u evaluated there */
      while (j < n && tout[j] < tnew - 1e-13 * fabs(tnew)) {
        double th = (tout[j] - t) / h_try, th1 = 1.0 - th, *row = Yout + (long)j * AB_NY;
        for (i = 0; i < AB_NERR; i++) {
          double yd = yn[i] - y[i], bs = h_try * k1[i] - yd, r4 = yd - h_try * k7[i] - bs,
                 r5 = h_try * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] +
                               D6 * k6[i] + D7 * k7[i]);
          row[i] = y[i] + th * (yd + th1 * (bs + th * (r4 + th1 * r5)));
        }
        /* the TV of (tout[j-1], tout[j]] is at most that of the steps covering it */
        for (i = AB_NERR; i < AB_NY; i++) { row[i] = yn[i] - lo_prev[i]; lo_prev[i] = y[i]; }
        if ((rc = ab_u_at(c, tout[j], row, Uout + j))) goto out;
        j++;
      }
      t = tnew;
      for (i = 0; i < AB_NY; i++) { y[i] = yn[i]; k1[i] = k7[i]; }
      u = un;
      steps++;
      fac = err > 0 ? 0.9 * pow(err, -0.2) : 5.0;
      if (fac > 5.0) fac = 5.0;
      if (last_rejected && fac > 1.0) fac = 1.0;
      if (fac < 0.2) fac = 0.2;
      /* a step cut short to land on an output time says nothing about the next one */
      h = (h_try < h && fac >= 1.0) ? h : h_try * fac;
      last_rejected = 0;
    } else {
      fac = 0.9 * pow(err, -0.2);
      if (fac < 0.2) fac = 0.2;
      h = h_try * fac;
      rejects++;
      last_rejected = 1;
    }
    if (h > hmax) h = hmax;
    if (h < 32 * 2.220446049250313e-16 * fmax(fabs(t), 1e-300)) { rc = 3; goto out; }
    /* the budget; landing on every output time costs a step each, allowed on top */
    if (steps + rejects > max_steps + (dense ? 0 : n)) { rc = 1; goto out; }
  }
out:
  st[0] += c->nfev - nfev0;
  st[1] += steps;
  st[2] += rejects;
  if (rc) { where[0] = t; where[1] = h; }
  return rc;
}

static int ab_ctx_open(ab_ctx *c) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, a, b, iw, w;
  ab_rhs_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  ab_u_work(&a, &b, &iw, &w);
  if (iw > sz_iw) sz_iw = iw;
  if (w > sz_w) sz_w = w;
  c->iw = (casadi_int *)malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  c->w = (casadi_real *)malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  c->nfev = 0;
  if (!c->iw || !c->w) { free(c->iw); free(c->w); return 4; }
  return 0;
}

static void ab_ctx_close(ab_ctx *c) {
  free(c->iw);
  free(c->w);
}

/* one run: returns a code (above); Yout holds AB_NY values per output time, Uout one */
static int ab_run(int nseg, const double *cuts, const double *P, const int *nout,
                  const double *tout, const double *y0, double rtol, double atol,
                  long max_steps, double *Yout, double *Uout, long *stats, double *where) {
  ab_ctx c;
  double y[AB_NY];
  int k, i, rc = 0;
  long row = 0;
  if (ab_ctx_open(&c)) return 4;
  for (i = 0; i < AB_NERR; i++) y[i] = y0[i];
  for (k = 0; k < nseg && !rc; k++) {
    c.p = P + (long)k * AB_NP;
    stats[3 * k] = stats[3 * k + 1] = stats[3 * k + 2] = 0;
    rc = ab_segment(&c, cuts[k], cuts[k + 1], y, nout[k], tout + row, 1, rtol, atol,
                    max_steps, Yout + row * AB_NY, Uout + row, stats + 3 * k, where);
    if (rc) where[2] = k;
    row += nout[k];
  }
  ab_ctx_close(&c);
  return rc;
}

/* many runs: run r has nseg[r] segments; its arrays start at the offsets given */
AB_EXPORT void ab_batch(int nrun, const int *nseg, const long *off_cut,
                        const double *cuts, const long *off_p, const double *P,
                        const long *off_seg, const int *nout, const long *off_out,
                        const double *tout, const double *Y0, double rtol,
                        double atol, long max_steps, double *Yout, double *Uout,
                        long *stats, double *where, int *codes) {
  int r;
  for (r = 0; r < nrun; r++)
    codes[r] = ab_run(nseg[r], cuts + off_cut[r], P + off_p[r], nout + off_seg[r],
                      tout + off_out[r], Y0 + (long)r * AB_NERR, rtol, atol, max_steps,
                      Yout + off_out[r] * AB_NY, Uout + off_out[r], stats + 3 * off_seg[r],
                      where + 3 * r);
}

/* True peaks (compiled.refine_peaks, the same rule in C). A sample interval whose bound
 * (|s(a)| + |s(b)| + safety TV) / 2 of some tracked signal s (u, x_i) exceeds that signal's
 * largest sample by more than peak_rtol is integrated again on AB_SUB equal steps, landing
 * on each; the sub-intervals that still can are refined again, AB_LEVELS rounds at most,
 * the AB_MAXC largest bounds a round. The new samples (all but the ends of each refined
 * interval) go to (Et, Ek, Ey) up to cap of them; ne says how many. */
#define AB_SUB 32
#define AB_LEVELS 8
#define AB_MAXC 64
#define AB_NS (1 + AB_NX)
typedef struct {
  double ex, a, h, y[AB_NERR];
  int k;
} ab_cand;

static int ab_cand_cmp(const void *pa, const void *pb) { /* the largest bound first */
  double a = ((const ab_cand *)pa)->ex, b = ((const ab_cand *)pb)->ex;
  return (a < b) - (a > b);
}

/* the excess of an interval between rows r0 and r1 (r1 holds its TV bound) */
static double ab_excess(const double *r0, double u0, const double *r1, double u1,
                        const double *peak, double safety) {
  double v0[AB_NS], v1[AB_NS], ex = 0.0;
  int s;
  ab_vals(r0, u0, v0);
  ab_vals(r1, u1, v1);
  for (s = 0; s < AB_NS; s++) {
    double b = 0.5 * (v0[s] + v1[s] + safety * r1[AB_NERR + s]) / fmax(peak[s], 1e-300);
    if (b > ex) ex = b;
  }
  return ex;
}

AB_EXPORT int ab_refine(int nseg, const double *P, const int *nout,
                        const double *tout, const double *Y, const double *U,
                        double rtol, double atol, long max_steps, double peak_rtol,
                        double safety, long cap, double *Et, long *Ek, double *Ey,
                        long *ne, long *stats, double *where) {
  ab_ctx c;
  double peak[AB_NS], v[AB_NS], ts[AB_SUB + 1], *Ys = 0, *Us = 0, y[AB_NY];
  ab_cand *cand = 0, *next = 0;
  long row, total = 0, nc = 0, nn, m, q;
  int k, j, s, i, level, rc = 0, opened = 0;
  *ne = 0;
  for (k = 0; k < nseg; k++) total += nout[k];
  for (s = 0; s < AB_NS; s++) peak[s] = 0.0;
  for (row = 0; row < total; row++) {
    ab_vals(Y + row * AB_NY, U[row], v);
    for (s = 0; s < AB_NS; s++) if (v[s] > peak[s]) peak[s] = v[s];
  }
  cand = (ab_cand *)malloc(sizeof(ab_cand) * (total > AB_MAXC * AB_SUB ? total
                                                                       : AB_MAXC * AB_SUB));
  next = (ab_cand *)malloc(sizeof(ab_cand) * AB_MAXC * AB_SUB);
  Ys = (double *)malloc(sizeof(double) * AB_MAXC * (AB_SUB + 1) * AB_NY);
  Us = (double *)malloc(sizeof(double) * AB_MAXC * (AB_SUB + 1));
  if (!cand || !next || !Ys || !Us || ab_ctx_open(&c)) { rc = 4; goto done; }
  opened = 1;
  for (k = 0, row = 0; k < nseg; row += nout[k], k++)
    for (j = 1; j < nout[k]; j++) {
      const double *r0 = Y + (row + j - 1) * AB_NY, *r1 = Y + (row + j) * AB_NY;
      double ex = ab_excess(r0, U[row + j - 1], r1, U[row + j], peak, safety);
      if (ex > 1 + peak_rtol) {
        cand[nc].ex = ex;
        cand[nc].k = k;
        cand[nc].a = tout[row + j - 1];
        cand[nc].h = tout[row + j] - tout[row + j - 1];
        for (i = 0; i < AB_NERR; i++) cand[nc].y[i] = r0[i];
        nc++;
      }
    }
  for (level = 0; level < AB_LEVELS && nc; level++) {
    qsort(cand, nc, sizeof(ab_cand), ab_cand_cmp);
    if (nc > AB_MAXC) nc = AB_MAXC;
    for (m = 0; m < nc; m++) { /* each interval on AB_SUB landing steps */
      double *Ym = Ys + m * (AB_SUB + 1) * AB_NY, *Um = Us + m * (AB_SUB + 1);
      k = cand[m].k;
      c.p = P + (long)k * AB_NP;
      ts[0] = cand[m].a;
      for (j = 1; j < AB_SUB; j++) ts[j] = cand[m].a + cand[m].h * j / AB_SUB;
      ts[AB_SUB] = cand[m].a + cand[m].h;
      for (i = 0; i < AB_NERR; i++) y[i] = cand[m].y[i];
      rc = ab_segment(&c, ts[0], ts[AB_SUB], y, AB_SUB + 1, ts, 0, rtol, atol, max_steps, Ym,
                      Um, stats + 3 * k, where);
      if (rc) { where[2] = k; goto done; }
      for (j = 0; j <= AB_SUB; j++) {
        ab_vals(Ym + j * AB_NY, Um[j], v);
        for (s = 0; s < AB_NS; s++) if (v[s] > peak[s]) peak[s] = v[s];
      }
      for (j = 1; j < AB_SUB; j++) { /* the ends are samples already */
        if (*ne >= cap) { rc = 6; where[0] = ts[j]; where[2] = k; goto done; }
        Et[*ne] = ts[j];
        Ek[*ne] = k;
        for (i = 0; i < AB_NERR; i++) Ey[*ne * AB_NERR + i] = Ym[j * AB_NY + i];
        (*ne)++;
      }
    }
    nn = 0; /* the sub-intervals that can still hide more, against the peaks found */
    for (m = 0; m < nc; m++) {
      double *Ym = Ys + m * (AB_SUB + 1) * AB_NY, *Um = Us + m * (AB_SUB + 1),
             hs = cand[m].h / AB_SUB;
      if (cand[m].h < 1e-15 * fmax(1.0, fabs(cand[m].a))) continue; /* t's resolution */
      for (q = 1; q <= AB_SUB; q++) {
        double ex = ab_excess(Ym + (q - 1) * AB_NY, Um[q - 1], Ym + q * AB_NY, Um[q], peak,
                              safety);
        if (ex > 1 + peak_rtol) {
          next[nn].ex = ex;
          next[nn].k = cand[m].k;
          next[nn].a = cand[m].a + cand[m].h * (q - 1) / AB_SUB;
          next[nn].h = hs;
          for (i = 0; i < AB_NERR; i++) next[nn].y[i] = Ym[(q - 1) * AB_NY + i];
          nn++;
        }
      }
    }
    for (m = 0; m < nn; m++) cand[m] = next[m];
    nc = nn;
  }
done:
  if (opened) ab_ctx_close(&c);
  free(cand);
  free(next);
  free(Ys);
  free(Us);
  return rc;
}

/* one evaluation of the generated right-hand side (the library's check before it is cached) */
AB_EXPORT int ab_probe(double t, const double *y, const double *p, double *dy,
                       double *u) {
  ab_ctx c;
  int rc;
  if (ab_ctx_open(&c)) return 4;
  c.p = p;
  rc = ab_eval(&c, t, y, dy, u);
  ab_ctx_close(&c);
  return rc;
}

/* the loop's outputs at n samples: sample j on segment seg[j] (its numbers P + seg[j] AB_NP),
 * states X + j AB_NX; OUT + j AB_NOUT receives them (the generated ab_out) */
AB_EXPORT int ab_outputs(long n, const double *T, const double *X, const long *seg,
                         const double *P, double *OUT) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  const casadi_real *arg[8];
  casadi_real *res[8];
  casadi_int *iw;
  casadi_real *w;
  long j;
  int rc = 0;
  ab_out_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  iw = (casadi_int *)malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  w = (casadi_real *)malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  if (!iw || !w) { free(iw); free(w); return 4; }
  for (j = 0; j < n && !rc; j++) {
    arg[0] = T + j;
    arg[1] = X + j * AB_NX;
    arg[2] = P + seg[j] * AB_NP;
    res[0] = OUT + j * AB_NOUT;
    if (ab_out(arg, res, iw, w, 0)) rc = 4;
  }
  free(iw);
  free(w);
  return rc;
}
