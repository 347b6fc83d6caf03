r"""The one fused loop: every part of a loop composed into one expression graph, by its wiring.

``control.interconnect`` routes signals in Python at every right-hand-side call. When
every part of a loop has a graph form, :class:`FusedLoop` composes them into a single
CasADi graph (with its exact Jacobian for the implicit solvers) wired by the loop's
own connection maps (``connect_map`` and ``output_map`` of the
``InterconnectedSystem``): it computes what python-control's ``dynamics`` and
``output`` compute, for a loop of any kind (regulation, tracking, MRAC), with any
adaptivebook blocks between plant and controller. The graph forms:

==========================================  =============================================
part                                        graph form
==========================================  =============================================
a StrictFeedback plant                      (1), with :math:`\theta(t)`, :math:`b(t)` in slots
the controller of a law (``GraphLaw``)      the law's step and output graphs
a ``control.StateSpace`` (reference model)  :math:`\dot x = Ax + Bu`, :math:`y = Cx + Du`
a ``sine_reference``                        :math:`y_r` and its derivatives, in :math:`t`
a command :math:`r(t)`                      a slot the simulator fills
a block of :mod:`adaptivebook.model.blocks`  its map, its signal in a slot
==========================================  =============================================

The graph's inputs are ``[t, X, slots, p, c]`` (``X`` the loop's state in its own
order, the slots the time-varying signals, ``p`` the law's constants, ``c`` the
numbers its claims need) and its outputs :math:`[\dot X, q_1, q_2, u]` and a checksum: the two
quadratures of the law's dissipation identity (:attr:`~adaptivebook.laws.base.Law.quadratures`)
ride along with the states. The graph is cached on the plant's system under a key that
describes its content (a hash of the law's graphs and the other parts' numbers), never
under a name a user could reuse.

Examples
--------
>>> import adaptivebook as ab
>>> from adaptivebook.sim.fused import FusedLoop, graph_parts
>>> loop = ab.paper.section5_loops()["Theorem2"]
>>> graph_parts(loop)[1]
''
>>> fl = FusedLoop(loop, {})
>>> fl.nx, fl.nout, len(fl.signal_slots())
(5, 7, 2)
"""

from __future__ import annotations

import math

import casadi as ca
import control as ct
import numpy as np

from ..core import engine
from ..core.engine import content_hash  # noqa: F401 - its name here, as before
from ..core.params import merged_params
from ..integration.backends import FusedGraph
from ..laws.base import GraphLaw, law_of
from ..model.references import SquareWave
from ..model.signals import Constant, Switching
from ..model.systems import plant_signals

__all__ = ["FusedLoop", "graph_parts", "content_hash"]


def _constant_on_segments(sig) -> bool:
    return (isinstance(sig, (Constant, Switching, SquareWave))
            or bool(getattr(sig, "constant_between_breakpoints", False)))


def _values(sig, T, size) -> np.ndarray:
    """``sig`` at the samples ``T``, shape ``(size, len(T))``."""
    if hasattr(sig, "values"):
        return np.asarray(sig.values(T), float).reshape(size, T.size)
    return np.column_stack([np.asarray(sig(float(t)), float).ravel() for t in T]
                           ).reshape(size, T.size)


# ----------------------------------------------------------------------------- graph forms
class _Part:
    """A subsystem's graph form: ``out(t, x, u, z)`` and ``dyn(t, x, u, z)`` as SX lists."""

    feedthrough = True
    slots: tuple = ()  # (key, signal, size)

    def key(self):  # pragma: no cover - every part defines it
        raise NotImplementedError


class _Plant(_Part):
    feedthrough = False

    def __init__(self, sys, sig):
        self.system = sig["system"]
        self.slots = (("theta", sig["theta"], self.system.q), ("b", sig["b"], 1))

    def key(self):
        return ("plant", self.system.n, self.system.q)

    def out(self, t, x, u, z):
        return list(x)

    def dyn(self, t, x, u, z):
        return self.system.sx_dynamics(list(x), list(z["theta"]), z["b"][0], u[0])


class _Law(_Part):
    def __init__(self, law, pvec, cvec):
        self.law, self.pvec, self.cvec = law, pvec, cvec
        self._memo = None

    def key(self):
        return ("law", self.law.content_key())

    def step(self, t, x, u, p):
        if self._memo is None or self._memo[0] is not x:
            self._memo = (x, self.law.graph_sx(t, u, x, p))
        return self._memo[1]

    def out(self, t, x, u, z):
        return list(ca.vertsplit(self.step(t, x, u, z["p"])[1]))

    def dyn(self, t, x, u, z):
        step = self.step(t, x, u, z["p"])[0]
        return [step[1 + j] for j in range(len(x))]


class _LTI(_Part):
    def __init__(self, sys):
        self.A, self.B = np.asarray(sys.A, float), np.asarray(sys.B, float)
        self.C, self.D = np.asarray(sys.C, float), np.asarray(sys.D, float)
        self.feedthrough = bool(np.any(self.D))

    def key(self):
        return ("lti", content_hash(self.A, self.B, self.C, self.D))

    @staticmethod
    def _mv(M, v):
        return [sum((float(M[i, j]) * v[j] for j in range(M.shape[1]) if M[i, j] != 0),
                    ca.SX(0)) for i in range(M.shape[0])]

    def out(self, t, x, u, z):
        cx = self._mv(self.C, x)
        return [a + b for a, b in zip(cx, self._mv(self.D, u))] if self.feedthrough else cx

    def dyn(self, t, x, u, z):
        return [a + b for a, b in zip(self._mv(self.A, x), self._mv(self.B, u))]


class _NL(_Part):
    """A ``control.NonlinearIOSystem`` of your own, its update and output functions traced.

    Both are called once with CasADi symbols for ``t``, ``x``, ``u`` (``x`` and ``u``
    as numpy arrays of symbols, so ``x[0]``, ``A @ x``, ``np.sin(x[1])`` work) and
    the system's params; the traces are checked against the functions themselves at
    a few points (to :math:`10^{-12}`, relative) before they are used.
    """

    def __init__(self, sys, params=None):
        self.sys = sys
        self.params = {**dict(sys.params or {}),
                       **{k: v for k, v in (params or {}).items() if k in (sys.params or {})}}
        self.upd, self.outf = _trace_nlsys(sys, self.params)
        self.feedthrough = (self.outf is not None and sys.ninputs > 0
                            and _depends_on_u(self.outf, sys))

    def key(self):
        return ("nlsys", content_hash(*(f for f in (self.upd, self.outf) if f is not None),
                                      self.outf is None))

    def out(self, t, x, u, z):
        if self.outf is None:
            return list(x)
        uu = ca.vertcat(*u) if u is not None else ca.SX.zeros(self.sys.ninputs)
        return ca.vertsplit(self.outf(t, ca.vertcat(*x), uu))

    def dyn(self, t, x, u, z):
        if self.upd is None:
            return []
        return ca.vertsplit(self.upd(t, ca.vertcat(*x), ca.vertcat(*u)))


def _depends_on_u(fn, sys) -> bool:
    t, x, u = ca.SX.sym("t"), ca.SX.sym("x", sys.nstates), ca.SX.sym("u", sys.ninputs)
    return bool(ca.depends_on(fn(t, x, u), u))


#: the points (t, then standard normal x and u from this seed) a traced system is checked at
_NL_CHECKS, _NL_SEED = 5, 20261224


def _trace_nlsys(sys, params):
    """``(update, output)`` of ``sys`` as CasADi Functions of ``(t, x, u)`` (``None``: the
    system has none), checked; raises ``TraceError`` naming the line that stopped it."""
    import warnings

    from ..model.signals import NoFloat, TraceError, short_error, sx_entries, user_line

    t = ca.SX.sym("t")
    x = ca.SX.sym("x", sys.nstates)
    u = ca.SX.sym("u", sys.ninputs)
    xs = np.array([x[i] for i in range(sys.nstates)], dtype=object)
    us = np.array([u[i] for i in range(sys.ninputs)], dtype=object)
    rng = np.random.default_rng(_NL_SEED)
    pts = [(0.3 + 2.1 * k, rng.standard_normal(sys.nstates), rng.standard_normal(sys.ninputs))
           for k in range(_NL_CHECKS)]
    fns = []
    for what, f, size in (("update", sys.updfcn, sys.nstates),
                          ("output", sys.outfcn, sys.noutputs)):
        if f is None or (what == "update" and sys.nstates == 0):
            fns.append(None)
            continue
        label = f"'{sys.name}' {what} function"
        try:
            with warnings.catch_warnings(), NoFloat():
                warnings.simplefilter("ignore")
                raw = f(t, xs, us, params)
        except Exception as err:  # noqa: BLE001 - the caller's code on symbols
            where = user_line(err, f)
            raise TraceError(f"the {label} cannot be traced: {short_error(err)}"
                             + (f" (at {where})" if where else "")) from None
        entries = sx_entries(raw, size, label)
        fn = ca.Function(what, [t, x, u], [ca.vertcat(*entries)])
        for tk, xk, uk in pts:
            try:
                want = np.asarray(f(tk, xk.copy(), uk.copy(), params), float).ravel()
            except Exception as err:  # noqa: BLE001 - the check's point may be outside its domain
                raise TraceError(f"the {label} could not be checked at t = {tk:g}: "
                                 f"{short_error(err)}") from None
            got = np.asarray(fn(tk, xk, uk), float).ravel()
            scale = max(float(np.max(np.abs(want))) if want.size else 0.0, 1e-300)
            if want.shape != got.shape or not np.all(
                    np.abs(got - want) <= 1e-12 * np.maximum(np.abs(want), 1e-6 * scale)):
                raise TraceError(
                    f"the {label} traced on symbols differs from its numeric value at t = "
                    f"{tk:g} (a branch on a value, random numbers, a state of its own?): its "
                    "trace is not trusted")
        fns.append(fn)
    return fns[0], fns[1]


class _Sines(_Part):
    feedthrough = False

    def __init__(self, info):
        self.info = info

    def key(self):
        i = self.info
        return ("sines", content_hash(i["a"], i["omega"], i["phase"], i["offset"], i["n"]))

    def out(self, t, x, u, z):
        return self.info["outputs_sx"](self.info, t)

    def dyn(self, t, x, u, z):
        return []


class _Command(_Part):
    feedthrough = False

    def __init__(self, signal):
        self.slots = (("r", signal, 1),)

    def key(self):
        return ("command",)

    def out(self, t, x, u, z):
        return [z["r"][0]]

    def dyn(self, t, x, u, z):
        return []


class _Block(_Part):
    def __init__(self, spec):
        self.spec = spec
        self.slots = (("w", spec.signal, spec.n_w),) if spec.n_w else ()

    def key(self):
        return ("block", self.spec.key())

    def out(self, t, x, u, z):
        return self.spec.sx(t, list(u), list(z.get("w", [])))

    def dyn(self, t, x, u, z):
        return []


def _form(sys, loop, params=None):
    """The graph form of one subsystem of ``loop``, or the reason it has none."""
    info = getattr(sys, "_adaptivebook", None) or {}
    if sys is loop.plant:
        sig = plant_signals(sys)
        if sig.get("system") is None:
            return "the plant is not an adaptivebook StrictFeedback plant"
        if sys.outfcn is not None:
            return "the plant has its own output function"
        return _Plant(sys, sig)
    if sys is loop.controller:
        law = law_of(sys)
        if not isinstance(law, GraphLaw):
            return "the controller is not one of adaptivebook's laws"
        return law  # completed with the params of the run
    if info.get("role") == "block":
        return _Block(info["spec"])
    if info.get("role") == "command":
        return _Command(info["signal"])
    if "outputs_sx" in info:  # a reference whose outputs are expressions of t
        return _Sines(info)
    if isinstance(sys, ct.StateSpace):
        return _LTI(sys)
    if isinstance(sys, ct.TransferFunction):
        return _LTI(ct.tf2ss(sys))
    if isinstance(sys, ct.NonlinearIOSystem) and not isinstance(sys, ct.InterconnectedSystem):
        from ..model.signals import TraceError

        try:
            return _NL(sys, params)
        except TraceError as err:
            return f"{err}; python-control's dynamics integrates it"
    return (f"'{sys.name}' ({type(sys).__name__}) has no expression graph (a system of your "
            "own: python-control's dynamics integrates it)")


def graph_parts(loop, params=None):
    """``(forms, why_not)``: every subsystem's graph form, or why the loop cannot be fused.

    ``why_not`` is ``""`` when every part has a graph form. ``params``: the run's
    (a traced system of your own is traced with them).
    """
    forms, why = [], []
    for sys in loop.syslist:
        f = _form(sys, loop, params)
        (why.append(f) if isinstance(f, str) else forms.append(f))
    return forms, "; ".join(why)


# ----------------------------------------------------------------------------- the loop
class FusedLoop(FusedGraph):
    """A whole loop as ONE expression graph, wired by the loop's own connection maps.

    ``rhs``/``jac`` (from :class:`~adaptivebook.integration.backends.FusedGraph`),
    ``signal_slots``/``start_segment`` (for the compiled back end), ``outputs_many``
    (the loop's outputs on many samples, one mapped call) and ``fail`` (naming the
    first quantity that is not finite, with the law's diagnosis).
    """

    def __init__(self, loop, params, quadratures: bool = True, claim_options=None):
        forms, why = graph_parts(loop, params)
        if why:
            raise ValueError(f"the loop cannot be fused: {why}")
        self.loop, self.ctrl = loop, loop.controller
        self.law = law_of(self.ctrl)
        self.cparams = merged_params(loop, self.ctrl, params)
        pvec = np.asarray(self.law.pvector(self.cparams), float).ravel()
        cvec = np.asarray(self.law.claim_numbers(loop, self.cparams, claim_options or {}),
                          float).ravel()
        parts = [_Law(f, pvec, cvec) if isinstance(f, GraphLaw) else f for f in forms]
        self.parts = parts
        self.system = plant_signals(loop.plant)["system"]
        self.nx = loop.nstates
        self.quad = bool(quadratures)
        self.nout = self.nx + (2 if self.quad else 0)
        self.labels = list(loop.state_labels)
        # the slots: (key, signal, size) of every part, in syslist order
        self.slot_list = [(k, s, n) for p in parts for (k, s, n) in p.slots]
        i = 1 + self.nx
        self.slot_index = []
        for _, _, n in self.slot_list:
            self.slot_index.append(i)
            i += n
        self.i_p = i
        self.law_part = next(p for p in parts if isinstance(p, _Law))
        key = ("fused_loop", tuple(p.key() for p in parts),
               content_hash(np.asarray(loop.connect_map), np.asarray(loop.output_map)),
               tuple(n for _, _, n in self.slot_list), pvec.size, cvec.size)
        cache = self.system._cache
        if key not in cache:
            cache[key] = _build(loop, parts, self.slot_list, pvec.size, cvec.size)
        *fns, self.out_reads = cache[key]
        self.fn, self.out_fn = (f.fresh() for f in fns[:2])
        self._in_fn = fns[2]  # the controller's inputs: only to diagnose a failure
        self.fn.inbuf[self.i_p:] = np.concatenate([pvec, cvec])
        const = [_constant_on_segments(s) for _, s, _ in self.slot_list]
        slots = [(i, k, s, n) for i, (k, s, n) in zip(self.slot_index, self.slot_list)]
        self._const_slots = [sl for sl, c in zip(slots, const) if c]
        self._varying_slots = [sl for sl, c in zip(slots, const) if not c]
        self.numbers = np.concatenate([pvec, cvec])

    # the time-varying inputs ---------------------------------------------------------------
    def signal_slots(self) -> list:
        """``(input index, signal)`` of the time-varying inputs of the graph."""
        return [(i, s) for i, (_, s, _) in zip(self.slot_index, self.slot_list)]

    @staticmethod
    def _fill(buf, t, slots):
        for i, key, s, n in slots:
            if key == "b":  # the plant's control gain: read as the simulator reads b
                buf[i] = s.value(t)  # (its sign checked at every step the solver takes)
            else:
                buf[i:i + n] = np.asarray(s(t), float).ravel()

    def start_segment(self, ta, tb):
        """Fix the signals that are constant on ``(ta, tb)`` (their value at its midpoint)."""
        self._fill(self.fn.inbuf, 0.5 * (ta + tb), self._const_slots)

    def _varying(self, buf, t):
        if self._varying_slots:  # at every right-hand-side call: nothing to do, mostly
            self._fill(buf, t, self._varying_slots)

    # outputs and failures --------------------------------------------------------------------
    def _matrix(self, T, XS, every: bool = False):
        T = np.atleast_1d(np.asarray(T, float))
        rows = [T[None, :], np.asarray(XS, float)[:self.nx]]
        rows += [_values(s, T, n) if reads or every else np.zeros((n, T.size))
                 for (_, s, n), reads in zip(self.slot_list, self.out_reads)]
        rows.append(np.broadcast_to(self.numbers[:, None], (self.numbers.size, T.size)))
        return np.vstack(rows)

    #: ``(T, Y)``: the outputs a compiled back end evaluated with the run (native)
    computed_outputs = None

    def outputs_many(self, T, XS):
        """The loop's outputs at many samples (one mapped call of the output graph)."""
        done, self.computed_outputs = self.computed_outputs, None
        if done is not None and done[0] is T:
            return done[1]
        return self.out_fn.many(self._matrix(T, XS))

    def outputs(self, t, X):
        """The loop's outputs at one sample (:meth:`outputs_many` on one column)."""
        return self.outputs_many(np.array([t]), np.asarray(X, float)[:, None])[:, 0]

    def fail(self, t, X):
        """Raise the law's simulation error naming the first quantity that is not finite."""
        out = self.fn.outbuf[:self.nout]
        bad = [i for i in range(self.nout) if not math.isfinite(out[i])]
        name = (self.labels[bad[0]] if bad and bad[0] < self.nx
                else "a dissipation quadrature")
        value = out[bad[0]] if bad else float("nan")
        lay = self.loop.state_offset[self.loop.syslist.index(self.ctrl)]
        xc = np.asarray(X, float)[lay:lay + self.ctrl.nstates]
        try:
            u = self._in_fn.fresh().many(
                self._matrix([t], np.asarray(X, float)[:, None], every=True))[:, 0]
            cause = self.law.diagnose(t, xc, u, self.cparams)
        except Exception:  # noqa: BLE001 - the diagnosis must never hide the failure
            cause = ""
        raise self.law.simulation_error(
            f"the derivative of {name} is {value} at t={t:.9g} s"
            + (f": {cause}" if cause else ""), t=t, signal=name)


def _build(loop, parts, slot_list, n_p, n_c):
    """The loop, output and controller-input Functions of one fused loop."""
    t = ca.SX.sym("t")
    X = engine.symbols("X", loop.nstates)
    slots = [engine.symbols(f"z{j}_{k}", n) for j, (k, _, n) in enumerate(slot_list)]
    p = engine.symbols("p", n_p)
    c = engine.symbols("c", n_c)
    zs, j = [], 0
    for part in parts:
        z = {"p": ca.vertcat(*p), "c": ca.vertcat(*c)}
        for (k, _, _) in part.slots:
            z[k] = slots[j]
            j += 1
        zs.append(z)
    syslist = loop.syslist
    xs = [X[loop.state_offset[i]:loop.state_offset[i] + s.nstates]
          for i, s in enumerate(syslist)]
    M = np.asarray(loop.connect_map, float)
    n_out = sum(s.noutputs for s in syslist)
    Y = [None] * n_out
    U = [None] * sum(s.ninputs for s in syslist)
    done = [False] * len(syslist)

    def inputs_of(i, stack=()):
        sys = syslist[i]
        i0 = loop.input_offset[i]
        for r in range(i0, i0 + sys.ninputs):
            if U[r] is None:
                cols = np.flatnonzero(M[r])
                for col in cols:
                    owner = next(k for k, s in enumerate(syslist)
                                 if loop.output_offset[k] <= col
                                 < loop.output_offset[k] + s.noutputs)
                    outputs_of(owner, stack + (i,))
                U[r] = sum((float(M[r, col]) * Y[col] for col in cols), ca.SX(0))
        return [U[r] for r in range(i0, i0 + sys.ninputs)]

    def outputs_of(i, stack=()):
        if done[i]:
            return
        if i in stack:  # pragma: no cover - adaptivebook's loops have no algebraic loop
            raise ValueError("the loop has an algebraic loop: it cannot be fused")
        part = parts[i]
        u = inputs_of(i, stack) if part.feedthrough else None
        y = part.out(t, xs[i], u, zs[i])
        o0 = loop.output_offset[i]
        for m, v in enumerate(y):
            Y[o0 + m] = v
        done[i] = True

    for i in range(len(syslist)):
        outputs_of(i)
    dX = []
    for i, part in enumerate(parts):
        if syslist[i].nstates:
            dX += list(part.dyn(t, xs[i], inputs_of(i), zs[i]))
    for i in range(len(syslist)):
        inputs_of(i)
    li = next(i for i, prt in enumerate(parts) if isinstance(prt, _Law))
    law_part = parts[li]
    u_law = inputs_of(li)
    step = law_part.step(t, xs[li], u_law, zs[li]["p"])[0]
    plant_i = next(i for i, prt in enumerate(parts) if isinstance(prt, _Plant))
    truth = {"theta": list(zs[plant_i]["theta"]), "b": zs[plant_i]["b"][0],
             "x": list(xs[plant_i])}
    quads = law_part.law.quadrature_sx(t, step, u_law, list(xs[li]), zs[li]["p"], truth,
                                       zs[li]["c"])
    outs = [*dX, *quads]
    check = sum(outs[1:], outs[0])
    flat = [t, *X, *[v for z in slots for v in z], *p, *c]
    OM = np.asarray(loop.output_map, float)
    allv = Y + U
    Yloop = [sum((float(OM[r, k]) * allv[k] for k in np.flatnonzero(OM[r])), ca.SX(0))
             for r in range(OM.shape[0])]
    Yv = ca.vertcat(*Yloop)
    # the slots the outputs read (theta and b seldom: they need not be sampled then)
    reads = tuple(bool(z) and bool(ca.depends_on(Yv, ca.vertcat(*z))) for z in slots)
    return (engine.Function("fused_loop", flat, [*outs, step[0], check]),
            engine.Function("fused_loop_out", flat, Yloop),
            engine.Function("fused_loop_law_in", flat, u_law), reads)

