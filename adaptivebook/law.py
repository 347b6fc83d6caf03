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

import numpy as np

from .params import ParamsCache
from .validation import InputError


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
        """The flat constant vector of the graphs (the checked values in ``pnames`` order)."""
        return np.concatenate([np.ravel(checked[name]) for name, _ in self.pnames])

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

    # graphs ----------------------------------------------------------------------------
    @property
    def graphs(self):
        """The law's expression graphs, built on first use (and after unpickling)."""
        if self._graphs is None:
            self._graphs = self._build_graphs()
        return self._graphs

    def _build_graphs(self):  # pragma: no cover - laws with graphs define it
        raise NotImplementedError(f"{type(self).__name__} has no expression graphs")
