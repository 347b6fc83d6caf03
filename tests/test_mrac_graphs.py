"""MRAC in one algebra: the law's graphs are what every path evaluates.

python-control's update/output functions of the controller, the fused loop graph, the
generic path's quadratures and the Lyapunov functions all read the graphs of
``adaptivebook.laws.mrac._law_graphs``; these tests hold the paths to each other at
random states (to round-off) and along runs (to the solver's tolerance).
"""

from __future__ import annotations

import pickle

import control as ct
import numpy as np
import pytest

import adaptivebook as ab
from adaptivebook import mrac as mr
from adaptivebook.integration.backends import GenericLoop
from adaptivebook.laws.tracking import SquareWave
from adaptivebook.sim.fused import FusedLoop

WING = ab.wingrock_system()
CASES = [(smooth, switching) for smooth in (False, True) for switching in (False, True)]


def _loop(smooth, switching):
    ctrl = mr.mrac_controller(WING, direction=-1, gamma_x=[2.0, 3.0], gamma_r=5.0,
                              gamma_w=[[4.0, 1.0], [1.0, 3.0]], Q=[[2.0, 0.5], [0.5, 1.0]])
    theta, b = (ab.paper.THETA, ab.paper.B) if switching else (ab.paper.THETA_NOMINAL, -2.0)
    return mr.mrac_loop(WING.plant(theta=theta, b=b), ctrl,
                        mr.mrac_reference_model(2, 2.0, smooth=smooth), SquareWave(0.2, 10.0))


def _r_of_t(loop):
    return lambda t: float(np.asarray(loop.signal(t)).ravel()[0])


def _states(loop, seed, count=15):
    """Random loop states and times (the scale of a run's, 0.5 on the estimates)."""
    rng = np.random.default_rng(seed)
    return [(rng.uniform(0.0, 20.0), rng.standard_normal(loop.nstates)) for _ in range(count)]


def _close(got, want, what):
    scale = 1.0 + np.abs(want).max()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * scale, err_msg=what)


@pytest.mark.parametrize("smooth, switching", CASES)
def test_python_control_functions_equal_the_fused_graph_at_random_states(smooth, switching):
    """The controller's updfcn/outfcn (python-control's), the interconnection's dynamics and
    output, and the fused graph agree to round-off."""
    loop = _loop(smooth, switching)
    ctrl = loop.controller
    pc = mr._Pieces(loop, {}, None, None)
    fused = FusedLoop(loop, {})  # the one fused loop, MRAC's law in it
    (p0, p1), (c0, c1), (r0, r1) = (pc.lay[k] for k in ("plant", "controller", "reference"))
    nx = loop.nstates
    for t, X in _states(loop, 11):
        fused.start_segment(t, t)  # the signals' values at t
        dX = fused.rhs(t, np.concatenate([X, [0.0, 0.0]]))
        u_fused = fused.fn.outbuf[nx + 2]
        # the controller alone, as python-control calls it: inputs x, xm, r (= rm)
        yr = loop.reference.output(t, X[r0:r1], [_r_of_t(loop)(t)])
        u_in = np.concatenate([X[p0:p1], yr[:2], yr[2:3]])
        upd = ctrl.updfcn(t, X[c0:c1], u_in, ctrl.params)
        out = ctrl.outfcn(t, X[c0:c1], u_in, ctrl.params)
        _close(dX[c0:c1], upd, "updfcn")
        _close(np.array([u_fused]), out[:1], "outfcn: u")
        # the whole interconnection
        _close(dX[:nx], np.asarray(loop.dynamics(t, X, [], {})), "dynamics")
        _close(fused.outputs(t, X), np.asarray(loop.output(t, X, [], {})), "output")


@pytest.mark.parametrize("smooth, switching", CASES)
def test_generic_quadratures_equal_the_fused_ones(smooth, switching):
    """The generic path's right-hand side, quadratures included, is the fused one (round-off),
    and the two paths' integrals of e'Qe and L agree along a run (solver tolerance)."""
    loop = _loop(smooth, switching)
    law = mr._law(loop.controller)
    fused = FusedLoop(loop, {})
    generic = GenericLoop(loop, {}, quadratures=law.quadrature_fn(loop, loop.controller.params,
                                                                   {}))
    for t, X in _states(loop, 5):
        fused.start_segment(t, t)
        Xq = np.concatenate([X, [0.0, 0.0]])
        want, got = fused.rhs(t, Xq), generic.rhs(t, Xq)
        _close(got[-2:], want[-2:], "integrands e'Qe, L")
        _close(got, want, "right-hand side")
    kw = dict(tf=4.0, x0=[0.1, -0.2], rtol=1e-10, atol=1e-12)
    fast = mr.simulate_mrac(loop, backend="scipy", **kw)
    slow = mr.simulate_mrac(loop, fast=False, **kw)
    assert fast.path == "fused" and slow.path == "generic"
    for key in ("int_eQe", "int_L"):
        a, b = fast.quadratures[key][-1], slow.quadratures[key][-1]
        assert a == pytest.approx(b, rel=1e-6, abs=1e-9), key
    if switching:
        assert abs(fast.quadratures["int_L"][-1]) > 1e-4  # a leftover to compare
    for res in (fast, slow):
        assert mr.mrac_dissipation(res)["relative"] < 1e-6


def test_lyapunov_functions_read_the_graphs():
    """mrac_lyapunov, mrac_dissipation and lyapunov_rate give the same V at a run's samples."""
    loop = _loop(True, True)
    res = mr.simulate_mrac(loop, tf=2.0, x0=[0.1, -0.2])
    V = mr.mrac_lyapunov(res)
    np.testing.assert_array_equal(V, mr.mrac_dissipation(res)["V"])
    for j in (0, res.time.size // 2, -1):
        d = mr.lyapunov_rate(loop, res.time[j], res.states[:, j])
        assert d["V"] == pytest.approx(V[j], rel=1e-14)


def test_pickled_controller_evaluates_the_same_law():
    loop = _loop(False, False)
    ctrl = loop.controller
    other = pickle.loads(pickle.dumps(ctrl))
    rng = np.random.default_rng(2)
    for _ in range(5):
        xc, u = rng.standard_normal(ctrl.nstates), rng.standard_normal(ctrl.ninputs)
        np.testing.assert_array_equal(other.updfcn(0.3, xc, u, other.params),
                                      ctrl.updfcn(0.3, xc, u, ctrl.params))
        np.testing.assert_array_equal(other.outfcn(0.3, xc, u, other.params),
                                      ctrl.outfcn(0.3, xc, u, ctrl.params))


def test_controller_in_a_users_own_interconnect():
    """python-control alone (ct.interconnect, ct.input_output_response) runs the law."""
    ctrl = mr.mrac_controller(WING, direction=-1, gamma_w=5.0)
    plant = WING.plant(theta=ab.paper.THETA_NOMINAL, b=-2.0)
    ref = mr.mrac_reference_model(2, 2.0)
    cmd = ct.nlsys(None, lambda t, x, u, p: np.array([0.2]), inputs=0, outputs=["r"],
                   name="cmd")
    sys = ct.interconnect([plant, ctrl, ref, cmd], name="mine",
                          connections=[["mrac.x1", "plant.x1"], ["mrac.x2", "plant.x2"],
                                       ["mrac.xm1", "refm.xm1"], ["mrac.xm2", "refm.xm2"],
                                       ["mrac.r", "refm.rm"], ["refm.r", "cmd.r"],
                                       ["plant.u", "mrac.u"]],
                          outlist=["plant.x1", "mrac.u"], inplist=[], check_unused=False)
    T = np.linspace(0.0, 2.0, 41)
    X0 = np.zeros(sys.nstates)
    X0[0] = 0.1
    mine = ct.input_output_response(sys, T, 0.0, X0, solve_ivp_kwargs={"rtol": 1e-10,
                                                                       "atol": 1e-12})
    loop = mr.mrac_loop(plant, ctrl, ref, SquareWave(0.2, 10.0))
    ours = mr.simulate_mrac(loop, tf=2.0, x0=[0.1, 0.0], rtol=1e-10, atol=1e-12)
    x1 = ours.outputs[ours.output_labels.index("x1")]
    assert mine.outputs[0][-1] == pytest.approx(x1[-1], rel=1e-6, abs=1e-9)
