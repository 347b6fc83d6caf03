r"""Parametric strict-feedback systems, eq. (1) of the paper, as plants.

.. math::

    \begin{aligned}
    \dot x_i &= \phi_i(x_1,\dots,x_i)^\top\theta(t) + x_{i+1},\quad i=1,\dots,n-1,\\
    \dot x_n &= \phi_n(x_1,\dots,x_n)^\top\theta(t) + b(t)\,u
    \end{aligned}

A :class:`StrictFeedback` holds the states and the regressor rows ``phi_i``
(sympy expressions, each a row of ``q`` entries). It checks what can be
checked of the paper's standing assumptions (``phi_i`` depends on
:math:`x_1, \dots, x_i` only; :math:`\phi_i(0) = 0`) and builds the plant as a
``control.NonlinearIOSystem`` for given time-varying :math:`\theta(t)` and
:math:`b(t)`.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import control as ct
import numpy as np
import sympy as sp

from ..core import engine
from ..core.expressions import to_expr
from ..core.validation import (
    InputError,
    InputTypeError,
    check_name,
    check_real,
    check_real_array,
    check_regressors,
)
from .signals import as_signal

__all__ = ["StrictFeedback", "scalar_system", "wingrock_system", "plant_signals"]


class StrictFeedback:
    r"""The system class (1): states ``x`` and regressors :math:`\phi_i(x_1, \dots, x_i)`.

    Parameters
    ----------
    states : sequence of sympy.Symbol
        :math:`x_1, \dots, x_n`; their names become the plant's state and output names.
    regressors : sequence of sequences
        ``n`` rows of ``q`` entries: row ``i`` is :math:`\phi_i^\top`, a function of
        :math:`x_1, \dots, x_i` only, vanishing at 0.
    name : str, optional
        A label used in plots and reports.

    Raises
    ------
    ValueError
        If the rows have different lengths, a row depends on a later state or
        on a symbol that is not a state, or a row does not vanish at :math:`x = 0`.

    Examples
    --------
    >>> from adaptivebook.model.systems import StrictFeedback
    >>> import sympy as sp
    >>> x1, x2 = sp.symbols("x1 x2")
    >>> wing = StrictFeedback([x1, x2], [[0, 0], [x1, x2]])
    >>> wing.n, wing.q
    (2, 2)
    """

    def __init__(self, states: Sequence[sp.Symbol], regressors, name: str = "system"):
        self.states = tuple(states)
        if not self.states or not all(isinstance(s, sp.Symbol) for s in self.states):
            raise ValueError("states must be a non-empty sequence of sympy Symbols")
        if len(set(self.states)) != len(self.states):
            raise ValueError("states must be distinct symbols")
        for s in self.states:  # sympy simplifies with assumptions: Abs(x1)*x1 -> x1**2
            keys = ("positive", "negative", "nonnegative", "nonpositive", "zero", "nonzero",
                    "integer", "rational")
            if any(getattr(s, f"is_{k}") is not None for k in keys):
                held = sorted(k for k in keys if getattr(s, f"is_{k}") is True)
                raise ValueError(
                    f"state {s} carries the sympy assumptions {held}: a state of (1) takes "
                    "every real value (x = 0 is the equilibrium, both signs occur), and sympy "
                    f"would simplify with them (Abs({s})*{s} -> {s}**2); use "
                    f"sp.Symbol({str(s)!r}) or real=True")
        if isinstance(name, str) and not name.strip():
            raise InputError(f"name={name!r} must be a non-empty label (it names the system "
                             "in plots and reports)")
        if not isinstance(name, str):
            raise InputTypeError(f"name must be a string (a label for plots and reports), got "
                                 f"{name!r}")
        if isinstance(regressors, sp.MatrixBase):  # Phi as an n x q matrix: its rows
            regressors = regressors.tolist()
        if isinstance(regressors, (str, bytes)) or not hasattr(regressors, "__iter__"):
            raise InputTypeError(f"regressors must be n rows of q entries (a list of lists or "
                                 f"an n x q sympy Matrix), got {regressors!r}")
        rows = []
        for i, r in enumerate(regressors):
            if isinstance(r, sp.MatrixBase):
                r = list(r)
            elif isinstance(r, (str, bytes, sp.Basic)) or not hasattr(r, "__iter__"):
                raise InputTypeError(
                    f"regressors row {i + 1} (phi_{i + 1}) must be a list of q entries, got "
                    f"{r!r}; for q = 1 write [[phi_1], [phi_2], ...]")
            rows.append(list(r))
        if len(rows) != len(self.states):
            raise ValueError(
                f"regressors must have one row per state: got {len(rows)} rows for "
                f"{len(self.states)} states"
            )
        lengths = {len(r) for r in rows}
        if len(lengths) != 1 or 0 in lengths:
            raise ValueError(f"every regressor row must have the same length q >= 1, got {lengths}")
        # text is parsed, never evaluated; 0.0 reads as 0 (sympy >= 1.13: Float(0) != 0)
        names = {str(s): s for s in self.states}
        self.phi = sp.Matrix([[to_expr(e, names, what=f"regressor phi_{i + 1}",
                                       unknown="symbol") for e in r]
                              for i, r in enumerate(rows)])
        self.name = name
        for i in range(len(rows)):  # a number beyond float64 is no coefficient of a plant
            for e in self.phi.row(i):
                for c in e.atoms(sp.Number):
                    try:
                        big = not np.isfinite(float(c))
                    except (OverflowError, TypeError):
                        big = True
                    if big:
                        raise InputError(
                            f"regressor phi_{i + 1} has the number {_short(c)}, beyond float64 "
                            f"(|v| <= {np.finfo(float).max:.3g}): its values cannot be computed")
        zero = {s: 0 for s in self.states}
        for i in range(len(rows)):
            allowed = set(self.states[: i + 1])
            for e in self.phi.row(i):
                extra = e.free_symbols - allowed
                later = extra & set(self.states)
                if later:
                    raise ValueError(
                        f"regressor phi_{i + 1} depends on {sorted(map(str, later))}: in the "
                        f"strict-feedback form (1) phi_{i + 1} may depend on "
                        f"x_1..x_{i + 1} only"
                    )
                if extra:
                    raise ValueError(
                        f"regressor phi_{i + 1} contains symbols {sorted(map(str, extra))} that "
                        "are not states; put unknown constants in theta"
                    )
                at0 = sp.simplify(e.subs(zero))
                if at0.is_zero is not True:
                    raise ValueError(
                        f"regressor phi_{i + 1} = {self.phi.row(i).tolist()[0]} does not vanish at "
                        f"x = 0 (it is {at0}): the paper requires phi_i(0) = 0 so that x = 0 is "
                        "an equilibrium and phi_i = Phi_i x"
                    )
        check_regressors(self.phi, self.states)  # real and smooth (the design differentiates)
        self._cache: dict = {}

    # pickling and copying: the description only; graphs and designs are rebuilt on demand
    def __getstate__(self):
        state = dict(self.__dict__)
        state["_cache"] = {}
        return state

    def __eq__(self, other):
        """Equal when the states and regressors are (the name is only a label)."""
        if self is other:
            return True
        if not isinstance(other, StrictFeedback):
            return NotImplemented
        return self.states == other.states and self.phi == other.phi

    def __hash__(self):
        return hash((self.states, tuple(self.phi)))

    def _functions(self):
        """``(Phi(x), rhs)`` as engine Functions (built once)."""
        if "functions" not in self._cache:
            x = engine.symbols("x", self.n)
            th = engine.symbols("theta", self.q)
            b, u = ca.SX.sym("b"), ca.SX.sym("u")
            phi = [engine.from_sympy(e, dict(zip(self.states, x))) for e in self.phi]
            self._cache["functions"] = (
                engine.Function("regressor", x, phi),
                engine.Function("plant_rhs", [*x, *th, b, u], self.sx_dynamics(x, th, b, u)),
            )
        return self._cache["functions"]

    def sx_dynamics(self, x, theta, b, u) -> list:
        """The right-hand side of (1) as expression graphs on given SX arguments."""
        mapping = dict(zip(self.states, x))
        rhs = []
        for i in range(self.n):
            f = sum((engine.from_sympy(self.phi[i, j], mapping) * theta[j]
                     for j in range(self.q)), ca.SX(0))
            rhs.append(f + (x[i + 1] if i < self.n - 1 else b * u))
        return rhs

    @property
    def n(self) -> int:
        """Number of states."""
        return len(self.states)

    @property
    def q(self) -> int:
        """Number of unknown parameters."""
        return self.phi.shape[1]

    @property
    def state_names(self) -> list[str]:
        return [str(s) for s in self.states]

    def regressor(self, x) -> np.ndarray:
        r"""``Phi(x)``: the ``n x q`` matrix whose rows are :math:`\phi_i(x)^\top`."""
        return self._functions()[0](np.asarray(x, dtype=float)).reshape(self.n, self.q)

    def dynamics(self, t: float, x, u: float, theta, b: float) -> list:
        """Right-hand side of (1) at given ``theta`` and ``b``.

        Examples
        --------
        >>> from adaptivebook.model.systems import StrictFeedback
        >>> import sympy as sp
        >>> x = sp.Symbol("x")
        >>> StrictFeedback([x], [[x**2]]).dynamics(0.0, [2.0], u=1.0, theta=[0.5], b=3.0)
        [5.0]
        """
        f = self._functions()[1]
        return f(np.concatenate([self._entries(x, self.n, "x", "states"),
                                 self._entries(theta, self.q, "theta", "regressor columns q"),
                                 [check_real(b, "b"), check_real(u, "u")]])).tolist()

    @staticmethod
    def _entries(value, size, name, what):
        if isinstance(value, np.ndarray) and value.dtype == np.float64 and value.size == size:
            return value.ravel()  # the simulator's own arrays: checked once, where they are made
        arr = np.ravel(check_real_array(value, name))
        if arr.size != size:
            raise InputError(f"{name} has {arr.size} entries, the system has {size} {what}")
        return arr

    def plant(self, theta, b, name: str = "plant") -> ct.NonlinearIOSystem:
        r"""The plant (1) as a ``control.NonlinearIOSystem``.

        Parameters
        ----------
        theta : Signal, array_like or callable
            :math:`\theta(t)`, of length ``q``.
        b : Signal, float or callable
            :math:`b(t)`.
        name : str
            The system's name in interconnections.

        Returns
        -------
        control.NonlinearIOSystem
            Input ``u``; states and outputs named after the states. The signals
            are kept on it (:func:`plant_signals`) for the simulator.

        Examples
        --------
        >>> from adaptivebook.model.systems import StrictFeedback
        >>> import sympy as sp
        >>> x = sp.Symbol("x")
        >>> sys = StrictFeedback([x], [[x**2]]).plant(theta=0.5, b=1.0)
        >>> sys.input_labels, sys.output_labels
        (['u'], ['x'])
        """
        name = check_name(name, "name", "the plant's name in the loop")
        th = as_signal(theta, "theta")
        bs = as_signal(b, "b").gain()  # b because the plant says so, whatever its label
        if th.dim != self.q:
            raise ValueError(f"theta has {th.dim} entries, the regressors need q = {self.q}")
        if bs.dim != 1:
            raise ValueError("b(t) must be scalar")
        sys = ct.nlsys(_PlantDynamics(self, th, bs), None, inputs=["u"], states=self.state_names,
                       outputs=self.state_names, name=name)
        sys._adaptivebook = {"role": "plant", "theta": th, "b": bs, "system": self}
        return sys

    def __repr__(self) -> str:
        return f"StrictFeedback(states={list(self.states)}, regressors={self.phi.tolist()})"


class _PlantDynamics:
    """``x' = Phi(x) theta(t) + [x_2..x_n, b(t) u]`` as a picklable update function."""

    def __init__(self, system, theta, b):
        self.system, self.theta, self.b = system, theta, b

    def __call__(self, t, x, u, params):
        return self.system.dynamics(t, x, u[0], self.theta(t), self.b.value(t))


def _short(c) -> str:
    try:
        text = str(c)
    except ValueError:  # past Python's int-to-str limit
        text = ""
    if not text or len(text) > 30:
        digits = (abs(int(c.p)).bit_length() * 0.30103 if isinstance(c, sp.Rational)
                  else float(sp.log(abs(c), 10)))
        return f"of about 1e{digits:.0f}"
    return text


def plant_signals(sys) -> dict:
    """The time-varying parameters a plant built by :meth:`StrictFeedback.plant` carries."""
    return getattr(sys, "_adaptivebook", {})


def scalar_system(name: str = "scalar") -> StrictFeedback:
    r"""The scalar plant of Section III: :math:`\dot x = b(t) u + a(t) x^2` (n = q = 1).

    Examples
    --------
    >>> from adaptivebook.model.systems import scalar_system
    >>> scalar_system().phi
    Matrix([[x**2]])
    """
    x = sp.Symbol("x")
    return StrictFeedback([x], [[x**2]], name=name)


def wingrock_system() -> StrictFeedback:
    r"""The wing-rock model of Section V: :math:`\phi_1 = 0`, :math:`\phi_2 = [x_1, x_2]`.

    ``x1`` is the roll angle phi (rad) and ``x2`` the roll rate p (rad/s).

    Examples
    --------
    >>> from adaptivebook.model.systems import wingrock_system
    >>> wingrock_system().phi
    Matrix([
    [ 0,  0],
    [x1, x2]])
    """
    x1, x2 = sp.symbols("x1 x2")
    return StrictFeedback([x1, x2], [[0, 0], [x1, x2]], name="wing rock")
