"""Loops of one shape reuse one interconnection (adaptivebook.loop.connect._SHAPES).

A loop built from a reused shape must be the loop ``ct.interconnect`` builds: its own
subsystems, params and containers, the same labels and maps, the same numbers.
"""

import pickle

import numpy as np
import pytest

import adaptivebook as ab
from adaptivebook.loop import connect as _connect
from adaptivebook.model import blocks

WING = ab.wingrock_system()
NOMINAL = np.asarray(ab.paper.THETA.nominal, float)


def _fresh(build):
    """``build()`` with the shape cache off (python-control interconnects anew)."""
    saved = _connect._shape_key
    _connect._shape_key = lambda *a: None
    try:
        return build()
    finally:
        _connect._shape_key = saved


def _section5(theta, sensor=()):
    plant = WING.plant(theta=theta, b=ab.paper.B, name="plant")
    ctrl = ab.theorem2_controller(WING, lam=0.6, delta=0.6, k=1, Gamma=1e-3)
    return ab.closed_loop(plant, ctrl, name="T2", sensor=sensor)


def _rhs(loop, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=loop.nstates)
    return loop._rhs(0.3, x, np.zeros(0)), loop._out(0.3, x, np.zeros(0))


@pytest.mark.parametrize("sensor", [(), "noise"])
def test_a_reused_shape_is_the_loop_interconnect_builds(sensor):
    make_sensor = (lambda: [blocks.sensor_noise(0.01, ["x1", "x2"], name="noise")]
                   ) if sensor else (lambda: ())
    first = _section5(ab.paper.THETA, make_sensor())
    other = 1.7 * NOMINAL
    reused = _section5(other, make_sensor())
    fresh = _fresh(lambda: _section5(other, make_sensor()))
    assert reused.syslist[0] is reused.plant and reused.syslist[1] is reused.controller
    assert reused.plant is not first.plant
    for name in ("state_labels", "input_labels", "output_labels", "state_offset",
                 "input_offset", "output_offset", "syslist_index", "name", "nstates",
                 "noutputs", "ninputs", "connection_type"):
        assert getattr(reused, name) == getattr(fresh, name), name
    for name in ("connect_map", "input_map", "output_map"):
        assert np.array_equal(getattr(reused, name), getattr(fresh, name)), name
    assert reused.params.keys() == fresh.params.keys()
    # the numbers: this loop's plant, not the first one's
    dx, y = _rhs(reused)
    dx_f, y_f = _rhs(fresh)
    assert np.array_equal(dx, dx_f) and np.array_equal(y, y_f)
    assert not np.array_equal(dx, _rhs(first)[0])
    # python-control's own entry points run it on its own subsystems
    assert np.array_equal(reused.updfcn(0.3, np.ones(reused.nstates), np.zeros(0), {}),
                          fresh.updfcn(0.3, np.ones(fresh.nstates), np.zeros(0), {}))


def test_a_reused_shape_shares_no_container():
    a = _section5(ab.paper.THETA)
    b = _section5(ab.paper.THETA)
    for name, value in a.__dict__.items():
        if isinstance(value, (dict, list, np.ndarray)):
            assert value is not b.__dict__[name], name
    b.connect_map[0, 0] = 7.0
    assert a.connect_map[0, 0] != 7.0


def test_a_reused_shape_simulates_and_pickles_as_a_fresh_one():
    theta = 0.6 * NOMINAL
    _section5(ab.paper.THETA)  # the shape is known
    reused = _section5(theta)
    fresh = _fresh(lambda: _section5(theta))
    r1 = ab.simulate(reused, 2.0, ab.paper.X0)
    r2 = ab.simulate(fresh, 2.0, ab.paper.X0)
    assert np.array_equal(r1.states, r2.states) and np.array_equal(r1.outputs, r2.outputs)
    back = pickle.loads(pickle.dumps(reused))
    assert np.array_equal(ab.simulate(back, 2.0, ab.paper.X0).states, r1.states)


def test_a_shape_that_warns_is_interconnected_each_time(monkeypatch):
    calls = []
    real = _connect.ct.interconnect

    def counting(*args, **kwargs):
        calls.append(1)
        import warnings
        warnings.warn("a warning of this shape", UserWarning, stacklevel=2)
        return real(*args, **kwargs)
    monkeypatch.setattr(_connect, "_SHAPES", {})
    monkeypatch.setattr(_connect.ct, "interconnect", counting)
    for _ in range(2):
        with pytest.warns(UserWarning, match="a warning of this shape"):
            _section5(ab.paper.THETA)
    assert len(calls) == 2 and not _connect._SHAPES
