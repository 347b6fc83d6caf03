"""Parameter signals (jumps, radius, sign) and Nussbaum functions (Definition 1).

Expected values are computed from the formulas of Section V and of
Definition 1 (analytic breakpoints ``k pi / omega``, the radius from the
nominal values, the antiderivative of ``xi^2 cos xi``), never copied from a
previous run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import adaptivebook as ab
from adaptivebook.model.signals import merged_breakpoints, square_wave_breakpoints

NOMINAL = np.array([-26.6667, 0.67485])  # Section V, wind-tunnel values at 30 deg


def analytic_breaks(omega, t0, tf, phase=0.0):
    """Zeros of sin(omega t + phase) strictly inside (t0, tf), from the formula."""
    out = []
    for k in range(-1000, 1000):
        t = (k * math.pi - phase) / omega
        if t0 < t < tf:
            out.append(t)
    return sorted(out)


# ----------------------------------------------------------------------------- Switching
def test_switching_values_on_both_sides_of_each_jump():
    th = ab.Switching(NOMINAL, relative=0.02, omega=3.0)
    eps = 1e-9
    for k, tb in enumerate(analytic_breaks(3.0, 0.0, 6.0), start=1):
        before, after = th(tb - eps), th(tb + eps)
        # sgn(sin 3t) is (-1)^(k-1) on ((k-1) pi/3, k pi/3) and (-1)^k after
        np.testing.assert_allclose((before - NOMINAL) / NOMINAL, 0.02 * (-1) ** (k - 1),
                                   rtol=1e-12)
        np.testing.assert_allclose((after - NOMINAL) / NOMINAL, 0.02 * (-1) ** k, rtol=1e-12)
    np.testing.assert_allclose(th(0.5), NOMINAL * 1.02, rtol=1e-15)


@pytest.mark.parametrize("t0, tf", [(0.0, 10.0), (0.5, 5.0), (math.pi / 3, 2 * math.pi),
                                    (2.0, 2.1), (0.0, 1.0)])
def test_switching_breakpoints_are_k_pi_over_3(t0, tf):
    th = ab.Switching(NOMINAL, relative=0.02, omega=3.0)
    got = th.breakpoints(t0, tf)
    expected = [k * math.pi / 3 for k in range(1, 100) if t0 < k * math.pi / 3 < tf]
    # an endpoint that is itself a jump (t0 = pi/3, tf = 2 pi) is not "strictly inside";
    # allow only that ambiguity of one rounding error at the ends
    got_inner = [t for t in got if abs(t - t0) > 1e-12 and abs(t - tf) > 1e-12]
    exp_inner = [t for t in expected if abs(t - t0) > 1e-12 and abs(t - tf) > 1e-12]
    assert len(got_inner) == len(exp_inner)
    np.testing.assert_allclose(got_inner, exp_inner, rtol=1e-14)
    assert all(t0 < t < tf for t in got)
    assert got == sorted(got)


@pytest.mark.parametrize("omega, phase", [(3.0, 0.5), (2.0, 4.0), (-3.0, 0.5), (5.0, 0.0)])
def test_square_wave_breakpoints_match_the_zeros_of_the_sine(omega, phase):
    got = square_wave_breakpoints(omega, 0.0, 3.0, phase)
    # zeros of sin(omega t + phase): omega t + phase = k pi
    expected = sorted(t for t in ((k * math.pi - phase) / omega for k in range(-50, 50))
                      if 0.0 < t < 3.0)
    np.testing.assert_allclose(got, expected, rtol=1e-13)
    s = ab.Switching([1.0], relative=0.5, omega=omega, phase=phase)
    for tb in got:  # the signal really jumps there
        assert s(tb - 1e-9)[0] != s(tb + 1e-9)[0]


@pytest.mark.parametrize("omega", [3.0, -3.0])
def test_square_wave_breakpoints_with_negative_phase(omega):
    phase = -0.5
    s = ab.Switching([1.0], relative=0.5, omega=omega, phase=phase)
    got = s.breakpoints(0.0, 3.0)
    expected = sorted(t for t in ((k * math.pi - phase) / omega for k in range(-50, 50))
                      if 0.0 < t < 3.0)
    np.testing.assert_allclose(got, expected, rtol=1e-13)


def test_section5_theta_radius_from_the_nominal_values():
    expected = math.hypot(0.02 * 26.6667, 0.02 * 0.67485)
    th = ab.paper.THETA
    assert th.radius() == pytest.approx(expected, rel=1e-12)
    assert round(th.radius(), 4) == 0.5335
    assert th.radius() < ab.paper.DELTA == 0.6  # Assumption 1 holds with delta = 0.6
    # the generic sampled radius (both sides of every jump) agrees with the closed form
    assert ab.Signal.radius(th) == pytest.approx(expected, rel=1e-12)
    # and it is a radius about the nominal: about the upper value it doubles
    assert th.radius(center=NOMINAL * 1.02) == pytest.approx(2 * expected, rel=1e-12)


def test_constant_signal_has_no_breakpoints_and_zero_radius():
    c = ab.Constant([1.0, -2.0])
    assert c.breakpoints(0.0, 10.0) == []
    assert c.radius() == 0.0
    assert c.radius(center=[1.0, -1.0]) == pytest.approx(1.0)


# ----------------------------------------------------------------------------- b(t)
def test_wingrock_b_sign_and_closest_to_zero():
    b = ab.wingrock_b()  # -2 + 0.2 sgn(sin 3t) cos t: inf |b| = 2 - 0.2 (t -> 0+, 2 pi)
    assert b.sign() == -1
    assert b.closest_to_zero() == pytest.approx(-1.8, abs=1e-9)
    assert b.min_abs() == pytest.approx(1.8, abs=1e-9)
    assert float(b(0.5)[0]) == pytest.approx(-2 + 0.2 * math.cos(0.5), rel=1e-15)
    assert float(b(1.5)[0]) == pytest.approx(-2 - 0.2 * math.cos(1.5), rel=1e-15)
    bp = ab.wingrock_b(offset=2.0)  # the opposite control direction
    assert bp.sign() == 1
    assert bp.closest_to_zero() == pytest.approx(1.8, abs=1e-9)
    np.testing.assert_allclose(b.breakpoints(0.0, 5.0), analytic_breaks(3.0, 0.0, 5.0),
                               rtol=1e-14)


@pytest.mark.parametrize("amplitude", [2.0, 2.5, -3.0])
def test_wingrock_b_amplitude_check(amplitude):
    with pytest.raises(ValueError, match=r"must be smaller than \|offset\|=2\.0.*"
                                         r"bounded away from zero \(Assumptions 2 and 3\)"):
        ab.wingrock_b(amplitude=amplitude)
    assert ab.wingrock_b(amplitude=1.9).min_abs() == pytest.approx(0.1, abs=1e-9)


def test_sign_of_a_sign_changing_signal_is_zero():
    assert ab.Custom(lambda t: np.cos(t), nominal=0.0).sign() == 0
    assert ab.Constant(0.0).sign() == 0


# ----------------------------------------------------------------------------- Custom, merged
def test_custom_breakpoints_are_filtered_and_sorted():
    c = ab.Custom(lambda t: 1.0 + (t > 2.0), nominal=1.5,
                  breakpoints=lambda t0, tf: [tf, 2.0, t0, 0.5, -1.0, tf + 1.0])
    assert c.breakpoints(0.0, 3.0) == [0.5, 2.0]
    assert c.breakpoints(1.0, 3.0) == [2.0]
    assert ab.Custom(lambda t: 1.0, nominal=1.0).breakpoints(0.0, 3.0) == []
    assert float(c(1.0)[0]) == 1.0 and float(c(2.5)[0]) == 2.0


def test_merged_breakpoints_is_the_sorted_union():
    a = ab.Switching([1.0], omega=3.0)  # k pi / 3
    b = ab.wingrock_b(omega=2.0)  # k pi / 2
    c = ab.Custom(lambda t: 1.0, nominal=1.0, breakpoints=lambda t0, tf: [1.0, math.pi])
    got = merged_breakpoints([a, b, c], 0.0, 5.0)
    expected = [math.pi / 3, math.pi / 2, 1.0, 2 * math.pi / 3, math.pi, 4 * math.pi / 3,
                3 * math.pi / 2]
    expected.sort()
    # pi is a jump of all three and appears once; 5 pi / 3 > 5 is left out
    assert len(got) == len(expected)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert merged_breakpoints([], 0.0, 5.0) == []
    assert merged_breakpoints([a], 0.0, 5.0) == pytest.approx(analytic_breaks(3.0, 0.0, 5.0),
                                                              abs=1e-12)
    # only the instants strictly inside (t0, tf)
    assert merged_breakpoints([a, b, c], 1.0, math.pi) == pytest.approx(
        [math.pi / 3, math.pi / 2, 2 * math.pi / 3], abs=1e-12)


# ----------------------------------------------------------------------------- Nussbaum values
def test_sinexp_matches_its_formula_at_random_points():
    N = ab.SinExp()
    rng = np.random.default_rng(20240501)
    xs = np.concatenate([rng.uniform(0.0, 5.0, 30), rng.uniform(0.0, N.xi_max, 30)])
    for x in xs:
        assert N(x) == pytest.approx(math.sin(x) * math.exp(x * x), rel=1e-12, abs=1e-300)
    assert N(0.0) == 0.0
    assert ab.nussbaum.sin_exp.enhanced is True


def test_squarecos_matches_its_formula_at_random_points():
    S = ab.SquareCos()
    rng = np.random.default_rng(7)
    for x in rng.uniform(0.0, 100.0, 30):
        assert S(x) == pytest.approx(x * x * math.cos(x), rel=1e-12, abs=1e-300)
    assert S.enhanced is False


def test_sinexp_overflow_boundary_is_sharp_and_never_returns_inf_or_nan():
    N = ab.SinExp()
    assert N.xi_max == pytest.approx(math.sqrt(math.log(np.finfo(float).max)), rel=1e-15)
    # every representable value up to xi_max is finite
    for x in np.concatenate([np.linspace(0.0, N.xi_max, 2001),
                             [np.nextafter(N.xi_max, 0.0), N.xi_max]]):
        assert math.isfinite(N(x))
    assert abs(N(N.xi_max)) > 1e300  # it really is at the edge of float64
    above = np.nextafter(N.xi_max, np.inf)
    with pytest.raises(ab.NussbaumOverflowError, match=r"overflows float64 at xi=26\.64"):
        N(above)
    with pytest.raises(ab.NussbaumOverflowError, match=r"xi=30 "):
        N(30.0)
    for bad in (math.inf, math.nan):
        with pytest.raises(ab.NussbaumOverflowError, match=r"xi=.* is not finite"):
            N(bad)
    assert issubclass(ab.NussbaumOverflowError, FloatingPointError)


def test_squarecos_overflow_boundary():
    S = ab.SquareCos()
    assert math.isfinite(S(S.xi_max))
    with pytest.raises(ab.NussbaumOverflowError, match=r"xi="):
        S(np.nextafter(S.xi_max, np.inf))


@pytest.mark.parametrize("N", [ab.SinExp(), ab.SquareCos()], ids=["SinExp", "SquareCos"])
def test_negative_xi_is_refused(N):
    with pytest.raises(ValueError, match=r"xi=-0\.5 < 0.*defined on \[0, inf\)"):
        N(-0.5)


# ----------------------------------------------------------------------------- Definition 1
def test_sinexp_is_enhanced_positive_part_dominates_at_ends_of_positive_lobes():
    N = ab.SinExp()
    ratios, growth = [], []
    for m in (1, 2, 3):  # sin > 0 on [2 pi m, 2 pi m + pi]; 7 pi < xi_max
        xi = 2 * math.pi * m + math.pi
        pos, neg = N.truncated_integrals(xi)
        ratios.append(pos / neg)
        growth.append(pos / xi)
    assert all(np.isfinite(ratios))
    assert ratios == sorted(ratios) and len(set(ratios)) == 3  # strictly increasing
    assert ratios[-1] > 1e3
    assert growth == sorted(growth) and growth[-1] > 1e3  # (1/xi) int N+ -> inf


def test_sinexp_is_enhanced_negative_part_dominates_at_ends_of_negative_lobes():
    N = ab.SinExp()
    ratios, growth = [], []
    for m in (1, 2, 3, 4):  # sin < 0 on [2 pi m - pi, 2 pi m]; 8 pi < xi_max
        xi = 2 * math.pi * m
        pos, neg = N.truncated_integrals(xi)
        ratios.append(neg / pos)
        growth.append(neg / xi)
    assert all(np.isfinite(ratios))
    assert ratios == sorted(ratios) and len(set(ratios)) == 4
    assert ratios[-1] > 1e3
    assert growth == sorted(growth) and growth[-1] > 1e3


def test_squarecos_is_not_enhanced_its_ratios_stay_bounded():
    S = ab.SquareCos()
    for m in range(1, 6):
        # cos > 0 ends at 2 pi m + pi/2, cos < 0 ends at 2 pi m + 3 pi/2
        pos, neg = S.truncated_integrals(2 * math.pi * m + math.pi / 2)
        assert 1.0 < pos / neg < 10.0
        pos, neg = S.truncated_integrals(2 * math.pi * m + 3 * math.pi / 2)
        assert 1.0 < neg / pos < 10.0


def test_truncated_integrals_agree_with_the_antiderivative():
    S = ab.SquareCos()

    def F(x):  # int_0^x t^2 cos t dt
        return x * x * math.sin(x) + 2 * x * math.cos(x) - 2 * math.sin(x)

    n = 200_001
    for xi in (1.0, 2 * math.pi + math.pi / 2, 11.0):
        pos, neg = S.truncated_integrals(xi, n=n)
        h = xi / (n - 1)
        # trapezoid error bound: xi h^2 / 12 max|f''|, |f''| <= 2 + 4 xi + xi^2
        bound = xi * h * h / 12 * (2 + 4 * xi + xi * xi)
        assert abs((pos - neg) - F(xi)) <= bound
        assert pos >= 0 and neg >= 0


def test_vectorized_values_equal_the_pointwise_calls():
    """Signal.values (one numpy pass for Constant, Switching, wingrock_b) equals __call__."""
    import adaptivebook as ab

    T = np.random.default_rng(0).uniform(0.0, 50.0, 5000)
    T = np.concatenate([T, np.arange(0, 17) * np.pi / 3])  # the jump instants themselves
    for sig in (ab.paper.B, ab.paper.THETA, ab.Constant([1.0, 2.0]), ab.wingrock_b(offset=2.0),
                ab.Switching([1.0, -3.0], relative=[0.1, 0.5], omega=2.0, phase=0.3)):
        pointwise = np.column_stack([sig(float(t)) for t in T])
        assert np.array_equal(sig.values(T), pointwise), sig
