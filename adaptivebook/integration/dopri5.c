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
 * every cut: the signals jump there), stepping exactly onto every output time of
 * the segment (sorted; the last one is the segment's end; one at its start is
 * recorded before the first step), with no call back to Python.
 * ab_batch runs many runs one after another.
 *
 * Return codes: 0 done; 1 step budget spent; 2 a non-finite derivative;
 * 3 step size below the resolution of t; 4 the generated function failed;
 * 5 stiffness detected (h * |lambda| beyond the method's stability boundary for
 *   AB_STIFF_STEPS accepted steps, and more than AB_STIFF_COST steps per sample spent).
 * where = (t, h, segment).
 */
#include <math.h>
#include <stdlib.h>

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

/* one run: returns a code (above); Yout holds AB_NY values per output time, Uout one */
CASADI_SYMBOL_EXPORT int ab_run(int nseg, const double *cuts, const double *P, const int *nout,
                                const double *tout, const double *y0, double rtol,
                                double atol, long max_steps, double *Yout, double *Uout,
                                long *stats, double *where) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  ab_ctx c;
  double y[AB_NY], yn[AB_NY], ys[AB_NERR], k1[AB_NY], k2[AB_NY], k3[AB_NY], k4[AB_NY],
      k5[AB_NY], k6[AB_NY], k7[AB_NY], u, un, us;
  int k, i, rc = 0, row = 0;
  ab_rhs_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  c.iw = (casadi_int *)malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  c.w = (casadi_real *)malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  if (!c.iw || !c.w) { free(c.iw); free(c.w); return 4; }
  for (i = 0; i < AB_NERR; i++) y[i] = y0[i];
  for (k = 0; k < nseg; k++) {
    double t = cuts[k], tend = cuts[k + 1], h, hmax = tend - cuts[k];
    long steps = 0, rejects = 0;
    int j = 0, last_rejected = 0, stiff = 0, calm = 0;
    c.p = P + (long)k * AB_NP;
    c.nfev = 0;
    for (i = AB_NERR; i < AB_NY; i++) y[i] = 0.0;
    if ((rc = ab_eval(&c, t, y, k1, &u))) goto fail;
    ab_first_step(&c, t, y, k1, hmax, rtol, atol, &h);
    while (j < nout[k]) {
      double target = tout[row], h_try = h, err = 0.0, fac;
      int hit = 0;
      if (target <= t) { /* an output time at the segment's start */
        for (i = 0; i < AB_NY; i++) Yout[(long)row * AB_NY + i] = y[i];
        Uout[row] = u;
        row++;
        j++;
        continue;
      }
      if (t + h_try >= target - 1e-13 * fabs(target)) { h_try = target - t; hit = 1; }
      else if (t + 1.5 * h_try > target) h_try = 0.5 * (target - t); /* no sliver step next */
      for (i = 0; i < AB_NERR; i++) ys[i] = y[i] + h_try * A21 * k1[i];
      if ((rc = ab_eval(&c, t + C2 * h_try, ys, k2, &us))) goto fail;
      for (i = 0; i < AB_NERR; i++) ys[i] = y[i] + h_try * (A31 * k1[i] + A32 * k2[i]);
      if ((rc = ab_eval(&c, t + C3 * h_try, ys, k3, &us))) goto fail;
      for (i = 0; i < AB_NERR; i++)
        ys[i] = y[i] + h_try * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
      if ((rc = ab_eval(&c, t + C4 * h_try, ys, k4, &us))) goto fail;
      for (i = 0; i < AB_NERR; i++)
        ys[i] = y[i] + h_try * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
      if ((rc = ab_eval(&c, t + C5 * h_try, ys, k5, &us))) goto fail;
      for (i = 0; i < AB_NERR; i++)
        ys[i] = y[i] + h_try * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] +
                                A65 * k5[i]);
      if ((rc = ab_eval(&c, t + h_try, ys, k6, &us))) goto fail;
      for (i = 0; i < AB_NY; i++)
        yn[i] = y[i] + h_try * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] +
                                B6 * k6[i]);
      if ((rc = ab_eval(&c, t + h_try, yn, k7, &un))) goto fail;
      for (i = 0; i < AB_NERR; i++) {
        double e = h_try * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] +
                            E7 * k7[i]);
        double q = fabs(e) / ab_scale(y[i], yn[i], rtol, atol);
        if (q > err) err = q;
      }
      if (!isfinite(err)) { rc = 2; goto fail; }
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
          if (++stiff >= AB_STIFF_STEPS && steps + rejects > AB_STIFF_COST * nout[k] + 200) {
            rc = 5;
            h = h_try;
            goto fail;
          }
        } else if (++calm >= 6) stiff = 0;
        t = hit ? target : t + h_try;
        for (i = 0; i < AB_NY; i++) { y[i] = yn[i]; k1[i] = k7[i]; }
        u = un;
        steps++;
        if (hit) {
          for (i = 0; i < AB_NY; i++) Yout[(long)row * AB_NY + i] = y[i];
          Uout[row] = u;
          row++;
          j++;
        }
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
      if (h < 32 * 2.220446049250313e-16 * fmax(fabs(t), 1e-300)) { rc = 3; goto fail; }
      if (steps + rejects > max_steps + nout[k]) { rc = 1; goto fail; } /* a step a sample */
    }
    stats[3 * k] = c.nfev;
    stats[3 * k + 1] = steps;
    stats[3 * k + 2] = rejects;
    continue;
  fail:
    stats[3 * k] = c.nfev;
    stats[3 * k + 1] = steps;
    stats[3 * k + 2] = rejects;
    where[0] = t;
    where[1] = h;
    where[2] = k;
    free(c.iw);
    free(c.w);
    return rc;
  }
  free(c.iw);
  free(c.w);
  return 0;
}

/* many runs: run r has nseg[r] segments; its arrays start at the offsets given */
CASADI_SYMBOL_EXPORT void ab_batch(int nrun, const int *nseg, const long *off_cut,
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

/* one evaluation of the generated right-hand side (the library's check before it is cached) */
CASADI_SYMBOL_EXPORT int ab_probe(double t, const double *y, const double *p, double *dy,
                                  double *u) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  ab_ctx c;
  int rc;
  ab_rhs_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  c.iw = (casadi_int *)malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  c.w = (casadi_real *)malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  if (!c.iw || !c.w) { free(c.iw); free(c.w); return 4; }
  c.p = p;
  c.nfev = 0;
  rc = ab_eval(&c, t, y, dy, u);
  free(c.iw);
  free(c.w);
  return rc;
}

/* the loop's outputs at n samples: sample j on segment seg[j] (its numbers P + seg[j] AB_NP),
 * states X + j AB_NX; OUT + j AB_NOUT receives them (the generated ab_out) */
CASADI_SYMBOL_EXPORT int ab_outputs(long n, const double *T, const double *X, const long *seg,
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
