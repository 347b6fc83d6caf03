r"""Enhanced Nussbaum functions (Definition 1 of the paper).

A smooth :math:`N:[0,\infty)\to\mathbb R` is *enhanced Nussbaum* when both the positive
and the negative parts of its integral grow faster than linearly **and** each
dominates the other infinitely often (the two ``limsup`` conditions). Lemma 1
then bounds :math:`V` and :math:`\xi` whenever :math:`\dot V\le(b(t)N(\xi)+1)\dot\xi` with
:math:`\dot\xi\ge0` and :math:`b(t)` of one unknown sign.

:math:`\sin(\xi)e^{\xi^2}` (the paper's choice) is enhanced: on each half period
the last lobe's integral, of order :math:`e^{\xi^2}`, outweighs all earlier lobes
together. The classical :math:`\xi^2\cos\xi` is a Nussbaum function but **not**
enhanced: its ratio of positive to negative integral stays bounded.
"""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from ..core.validation import InputError, InputTypeError

__all__ = ["NussbaumFunction", "SinExp", "SquareCos", "NussbaumOverflowError", "sin_exp"]

XI = sp.Symbol("xi", nonnegative=True)


class NussbaumOverflowError(FloatingPointError):
    """N(xi) cannot be represented as a finite float at this xi."""


class NussbaumFunction:
    """A Nussbaum function with its formula, its value and its truncated integrals.

    Subclasses set ``expr`` (a sympy expression in :data:`XI`), ``enhanced``
    and ``xi_max`` (the largest ``xi`` where the value is finite in float64).
    """

    expr: sp.Expr
    enhanced: bool
    xi_max: float
    name: str

    def __init__(self):
        self._f = sp.lambdify(XI, self.expr, "math")
        self._f_np = sp.lambdify(XI, self.expr, "numpy")

    def __getstate__(self):  # the lambdified functions are rebuilt, not pickled
        return {k: v for k, v in self.__dict__.items() if k not in ("_f", "_f_np", "_key")}

    def __setstate__(self, state):
        self.__dict__.update(state)
        NussbaumFunction.__init__(self)

    def many(self, xi) -> np.ndarray:
        """N on an array of xi, with the same checks as a single call."""
        if np.iscomplexobj(xi):
            raise InputTypeError("xi must be real")
        xi = np.asarray(xi, dtype=float)
        if xi.size and (not np.all(np.isfinite(xi)) or xi.max() > self.xi_max):
            bad = float(xi[~np.isfinite(xi) | (xi > self.xi_max)][0])
            return np.array([self(bad)])  # raises with the message naming xi
        if xi.size and xi.min() < 0:
            self(float(xi.min()))
        return np.broadcast_to(np.asarray(self._f_np(xi), float), xi.shape).copy()

    def key(self) -> tuple:
        """What the function computes: its formula and float range (a cache key by content).

        Two functions with equal keys give equal graphs, whatever their names: a subclass
        that keeps the paper's ``name`` but changes ``expr`` gets its own graphs.

        Examples
        --------
        >>> from adaptivebook.model.nussbaum import SinExp
        >>> import sympy as sp
        >>> class Twice(SinExp):
        ...     expr = 2 * SinExp.expr
        >>> Twice().name == SinExp().name, Twice().key() == SinExp().key()
        (True, False)
        """
        kept = self.__dict__.get("_key")  # srepr costs 0.1 ms: kept while expr is the same
        if kept is None or kept[0] is not self.expr or kept[1][1] != float(self.xi_max):
            kept = self.__dict__["_key"] = (self.expr, (sp.srepr(self.expr),
                                                        float(self.xi_max)))
        return kept[1]

    @property
    def latex(self) -> str:
        return r"\mathcal{N}(\xi) = " + sp.latex(self.expr)

    def __call__(self, xi: float) -> float:
        if isinstance(xi, (bool, np.bool_, str, bytes)) or np.iscomplexobj(xi):
            raise InputTypeError(f"xi must be a real number, got {xi!r}")
        try:
            xi = float(xi)
        except (TypeError, ValueError):
            raise InputTypeError(f"xi must be a real number, got {xi!r}") from None
        if not math.isfinite(xi):
            raise NussbaumOverflowError(f"xi={xi} is not finite")
        if xi < 0:
            raise InputError(
                f"xi={xi} < 0: the enhanced Nussbaum function is defined on [0, inf) "
                "(Definition 1). In a run xi' = kappa s_n^2 >= 0 keeps xi >= xi(0) >= 0, so a "
                "negative xi there is the solver's round-off (see "
                "adaptivebook.core.validation.usable_horizon) or a rejected trial step"
            )
        if xi > self.xi_max:
            raise NussbaumOverflowError(
                f"N(xi) overflows float64 at xi={xi:.6g} (> {self.xi_max:.4g}) for {self.name}"
            )
        value = self._f(xi)
        if not math.isfinite(value):  # pragma: no cover - guarded by xi_max
            raise NussbaumOverflowError(f"N(xi) is not finite at xi={xi:.6g} for {self.name}")
        return value

    def clipped(self, xi: float) -> float:
        r"""``N(max(xi, 0))``: the law on a solver's trial point, where ``xi`` may dip below 0.

        Rejected trial steps of an explicit solver can evaluate the right-hand
        side at :math:`\xi < 0`; the accepted trajectory keeps :math:`\xi \ge 0` and is the
        one to check.

        Examples
        --------
        >>> from adaptivebook.model.nussbaum import SinExp
        >>> SinExp().clipped(-1e-3)
        0.0
        """
        return self(xi if xi > 0.0 else 0.0)

    def truncated_integrals(self, xi_end: float, n: int = 200_001) -> tuple[float, float]:
        r"""The integrals :math:`\int_0^{\xi_e} N^+` and :math:`\int_0^{\xi_e} N^-`, by trapezoids.

        :math:`\xi_e` is ``xi_end``.
        """
        grid = np.linspace(0.0, xi_end, n)
        vals = np.array([self(x) for x in grid])
        pos = np.trapezoid(np.maximum(vals, 0.0), grid)
        neg = np.trapezoid(np.maximum(-vals, 0.0), grid)
        return float(pos), float(neg)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name})"


class SinExp(NussbaumFunction):
    r""":math:`N(\xi) = \sin(\xi) \exp(\xi^2)`, the enhanced Nussbaum function of Section V.

    Examples
    --------
    >>> from adaptivebook.model.nussbaum import SinExp
    >>> N = SinExp()
    >>> round(N(1.0), 4)
    2.2874
    >>> N(30.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.model.nussbaum.NussbaumOverflowError: N(xi) overflows float64 at xi=30 ...
    """

    expr = sp.sin(XI) * sp.exp(XI**2)
    enhanced = True
    xi_max = math.sqrt(math.log(np.finfo(float).max))  # about 26.64
    name = "sin(xi)*exp(xi**2)"

    def __call__(self, xi: float) -> float:
        if isinstance(xi, float) and 0.0 <= xi <= self.xi_max:  # the common case, unchecked
            return math.sin(xi) * math.exp(xi * xi)
        return super().__call__(xi)


class SquareCos(NussbaumFunction):
    r""":math:`N(\xi) = \xi^2 \cos(\xi)`: a Nussbaum function that is **not** enhanced.

    Offered to show Lemma 1 failing (exercise of notebook 09); the
    controllers refuse it unless ``allow_non_enhanced=True``.

    Examples
    --------
    >>> from adaptivebook.model.nussbaum import SquareCos
    >>> SquareCos().enhanced
    False
    """

    expr = XI**2 * sp.cos(XI)
    enhanced = False
    xi_max = 1e150
    name = "xi**2*cos(xi)"


sin_exp = SinExp()
"""The paper's choice, ready to pass as ``nussbaum=``."""
