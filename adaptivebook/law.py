"""What every controller's law shares: its params schema, a value-keyed cache, pickling.

Regulation (:mod:`adaptivebook.controllers`: Theorem 1, Theorem 2, the
``lambda = 0`` baseline, Section III), tracking (:mod:`adaptivebook.tracking`)
and MRAC (:mod:`adaptivebook.mrac`) are three kinds of one :class:`Law`. A law
declares

* ``prefix`` and ``pnames``, its design constants ``[(name, size), ...]``: the
  python-control params ``<prefix><name>`` of the controller;
* ``check_param(name, value)``: one constant validated, naming the parameter and
  the assumption it serves;
* optionally ``vector_params`` (constants kept as arrays), ``_derived(c)`` (what
  follows from the constants, e.g. MRAC's ``P``), ``_vector(checked, c)`` (the
  flat vector its graphs read) and ``_build_graphs()``.

The base turns python-control ``params`` into ``constants(params)`` and
``pvector(params)``, computed once per distinct *value* of the params (never
keyed by ``id()``), and pickles the description only (graphs and cache are
rebuilt on first use in the receiving process).

Examples
--------
>>> import adaptivebook as ab
>>> ctrl = ab.theorem2_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=1, Gamma=1e-3)
>>> law = ab.controller_info(ctrl)["core"]
>>> isinstance(law, Law), law.constants(ctrl.params)["lam"]
(True, 0.6)
"""

from __future__ import annotations

import math

import numpy as np

from .params import ParamsCache
from .validation import InputError


def freeze_time(lam: float, mu_max: float) -> float:
    """``T = ln(mu_max)/lambda``: from then on ``mu`` is constant (``inf``: never).

    Examples
    --------
    >>> round(freeze_time(0.5, 100.0), 4), freeze_time(0.0, 10.0)
    (9.2103, inf)
    """
    if lam == 0 or not math.isfinite(mu_max):
        return math.inf
    return math.log(mu_max) / lam


class Law:
    """Base of every controller's law (see the module docstring)."""

    prefix: str = "ctrl_"
    pnames: list = []
    vector_params: tuple = ()  # constants presented as arrays even when of size 1
    matrix_params: tuple = ("Gamma",)  # presented as q x q

    def _init_runtime(self):
        self._graphs = None
        self._pcache = ParamsCache()  # keyed by value

    # pickling: the description only --------------------------------------------------
    def __getstate__(self):
        state = dict(self.__dict__)
        for key in ("_graphs", "_pcache"):
            state.pop(key, None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._init_runtime()

    # params ----------------------------------------------------------------------------
    @property
    def n_p(self) -> int:
        """Length of the constant vector the graphs read."""
        return sum(size for _, size in self.pnames)

    def check_param(self, name: str, value):  # pragma: no cover - every law defines it
        raise NotImplementedError

    def _values(self, params: dict) -> list:
        try:
            return [params[self.prefix + name] for name, _ in self.pnames]
        except KeyError as err:
            raise InputError(f"params lack {err.args[0]!r}: this controller's constants are "
                             f"{[self.prefix + n for n, _ in self.pnames]}") from None

    def _present(self, name: str, value):
        """How ``constants`` shows one checked constant: float, array or q x q matrix."""
        v = np.asarray(value)
        if name in self.matrix_params:
            return v.reshape(self.q, self.q)
        if name in self.vector_params or v.size != 1:
            return v
        return float(v.ravel()[0])

    def _derived(self, c: dict) -> dict:
        """Quantities that follow from the constants (none by default)."""
        return {}

    def _vector(self, checked: dict, c: dict):
        """The flat constant vector of the graphs (the checked values in ``pnames`` order).

        ``mu_max`` enters as the freezing time ``T = ln(mu_max)/lambda`` the graphs read.
        """
        vec = np.concatenate([np.ravel(checked[name]) for name, _ in self.pnames])
        names = [name for name, _ in self.pnames]
        if "mu_max" in names:
            j = sum(size for _, size in self.pnames[:names.index("mu_max")])
            vec[j] = freeze_time(c["lam"], c["mu_max"])
        return vec

    def _build(self, values):
        checked = {name: self.check_param(name, v) for (name, _), v in zip(self.pnames, values)}
        c = {name: self._present(name, v) for name, v in checked.items()}
        c.update(self._derived(c))
        return self._vector(checked, c), c

    def constants(self, params: dict) -> dict:
        """The effective design constants under ``params``, by name (validated, cached)."""
        values = self._values(params)
        return dict(self._pcache.get(values, lambda: self._build(values))[1])

    def pvector(self, params: dict) -> np.ndarray:
        """The graphs' constant vector from python-control ``params`` (validated, cached)."""
        values = self._values(params)
        return self._pcache.get(values, lambda: self._build(values))[0]

    # the remedy mu_max: the instant mu freezes -----------------------------------------
    def freeze_time(self, params: dict) -> float:
        """``T = ln(mu_max)/lambda`` under ``params`` (``inf``: never; no ``mu_max``: never).

        Examples
        --------
        >>> import adaptivebook as ab
        >>> c = ab.theorem2_controller(ab.wingrock_system(), lam=0.5, delta=0.6, k=1,
        ...                            Gamma=1e-3, mu_max=100.0)
        >>> core = ab.controller_info(c)["core"]
        >>> round(core.freeze_time(c.params), 4)
        9.2103
        """
        if "mu_max" not in [name for name, _ in self.pnames]:
            return math.inf
        c = self.constants(params)
        return freeze_time(c["lam"], c["mu_max"])

    def breakpoints(self, params: dict, t0: float, tf: float) -> list[float]:
        """The instants in ``(t0, tf)`` where the law jumps: ``[T]`` when mu freezes there.

        At ``T`` the rate ``lambda(t)`` that the recursion sees drops from
        ``lambda`` to 0, so ``alpha_i``, ``z_i`` (``i >= 2``) and ``u`` jump
        while the states stay continuous: a solver should restart there.

        Examples
        --------
        >>> import math
        >>> import adaptivebook as ab
        >>> c = ab.theorem1_controller(ab.wingrock_system(), lam=0.5, delta=0.6, k=1,
        ...                            Gamma=1e-3, rho_hat0=-0.3, mu_max=math.e)
        >>> ab.controller_info(c)["core"].breakpoints(c.params, 0.0, 5.0)
        [2.0]
        """
        T = self.freeze_time(params)
        return [T] if t0 < T < tf else []

    # graphs ----------------------------------------------------------------------------
    @property
    def graphs(self):
        """The law's expression graphs, built on first use (and after unpickling)."""
        if self._graphs is None:
            self._graphs = self._build_graphs()
        return self._graphs

    def _build_graphs(self):  # pragma: no cover - laws with graphs define it
        raise NotImplementedError(f"{type(self).__name__} has no expression graphs")


class GraphLaw(Law):
    """A law evaluated as two expression graphs on ``[t, inputs, states, constants]``.

    ``graphs = (step, out)``: ``step`` gives ``[u, states', ...]`` (the
    estimators' dynamics follow ``u``), ``out`` the controller's outputs. The
    update and output functions python-control calls, and the evaluation on
    many samples, are the same for every such law.
    """

    def _fill(self, t, xc, u, params):
        f = self.graphs[0].inbuf
        ni, ns = len(self.inputs), self.nstates
        f[0] = t
        f[1:1 + ni] = u
        f[1 + ni:1 + ni + ns] = xc
        f[1 + ni + ns:] = self.pvector(params)

    def updfcn(self, t, xc, u, params):
        """The estimators' dynamics (python-control's update function)."""
        step = self.graphs[0]
        self._fill(t, xc, u, params)
        step.trigger()
        return step.outbuf[1:1 + self.nstates].copy()

    def outfcn(self, t, xc, u, params):
        """The controller's outputs, ``u`` first (python-control's output function)."""
        step, out = self.graphs
        self._fill(t, xc, u, params)
        out.inbuf[:] = step.inbuf
        out.trigger()
        return out.outbuf.copy()

    def outputs_many(self, T, XC, U, params, fn=None):
        """:meth:`outfcn` on many samples: ``XC`` (nstates, len(T)), ``U`` (ninputs, len(T)).

        ``fn`` is the outputs Function to use (one with its own buffers, see
        :meth:`adaptivebook.engine.Function.fresh`); default the shared one.
        """
        T = np.atleast_1d(np.asarray(T, float))
        P = np.broadcast_to(self.pvector(params)[:, None], (self.n_p, T.size))
        return (fn or self.graphs[1]).many(np.vstack([T[None, :], U, XC, P]))
