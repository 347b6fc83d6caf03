r"""Parameter studies (Monte Carlo and grids) on one machine or on a Dask cluster.

A :class:`Study` is a small, picklable *description*: which system (a named
example or a :class:`System` given by state names and regressor strings),
which controllers, the constants, the distributions or grids of what varies,
how many runs, and a seed. Nothing in it is generated code: every run is
rebuilt from the description on the worker that runs it (the system and its
designs are cached per worker process, and so is a controller for the runs whose
constants it reads are equal: ``LawEntry.study_reads``), simulated with
:func:`~adaptivebook.sim.simulator.simulate` and reduced to its figures of merit.

* Run ``i`` draws its parameters from ``numpy.random.SeedSequence(seed).spawn(runs)[i]``
  alone, so the table is the same for every executor and every worker count.
* A run that fails (:class:`~adaptivebook.sim.simulator.SimulationError`, a broken
  assumption, an overflow) is recorded with ``status = "failed"`` and its
  reason; the study goes on. A programming error (a plain ``ValueError`` such as
  numpy's broadcast error, ``TypeError``, ``ZeroDivisionError``, ...) is not a failed
  run: it propagates, with a note naming the run (see :func:`_run_errors`).
* pandas and pyarrow (the optional ``[studies]`` extra) are checked before the
  first run: ``pip install "adaptivebook[studies]"``.
* Executors: ``"serial"``; ``"process"`` (``concurrent.futures.ProcessPoolExecutor``,
  the default: nothing to start); ``"dask"`` (``dask.distributed``: a
  ``LocalCluster`` started for you, or the address of a running scheduler).

The result (:class:`StudyResult`) holds a tidy ``pandas.DataFrame``, one row
per run and controller, and :math:`|x(t)|` of every run on a common time grid
(for the band plot).

Before each simulation the run also computes, from its initial conditions and
constants only, the bound :math:`V_\mathrm{bound}` (``V_bound``) on the Lyapunov
function that the proofs give: :math:`V(t) \le V(0)` (Theorem 1, the baseline,
Section III-A/B) and, for the Nussbaum controllers,
:math:`V(t) \le V(0) + \max_{[\xi_0, \xi_\mathrm{bound}]} G` with

.. math::

    G(\xi) = \int_{\xi_0}^{\xi}
             \left(1 + \max_{b \in [b_\mathrm{lo}, b_\mathrm{hi}]} b\, N(s)\right) ds

(:math:`[b_\mathrm{lo}, b_\mathrm{hi}]` the range of :math:`b(t)`) and
:math:`\xi_\mathrm{bound}` (``xi_bound``) the first :math:`\xi` where :math:`G = -V(0)`
(:math:`V \ge 0` keeps :math:`\xi` below it: the argument of Lemma 1, computed). The
ratio ``s_ratio``, :math:`\max_t |s(t)| / \sqrt{2 V_\mathrm{bound}}`, must then be at
most 1 on every run; it is a check that can fail, unlike a constant fitted to the
same trajectory.

Examples
--------
>>> from adaptivebook import studies
>>> st = studies.Study("section5", controllers=("Theorem2",), runs=2, tf=1.0, seed=3,
...                    vary={"x0": studies.Uniform((-1.5, -3.0), (1.5, 3.0))})
>>> res = studies.run_study(st, executor="serial")
>>> res.table[["run", "controller", "status"]].values.tolist()
[[0, 'Theorem2', 'ok'], [1, 'Theorem2', 'ok']]
>>> bool((res.table["s_ratio"] <= 1).all())
True
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import multiprocessing
import os
import shutil
import sys
import threading
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.validation import InputError
from ..laws import registry as _registry
from ..laws.base import law_of
from ..model.systems import plant_signals

__all__ = [
    "Uniform", "LogUniform", "Choice", "Grid", "System", "Study", "StudyResult",
    "EXAMPLES", "QUANTITIES", "default_study", "run_study", "run_one", "run_rng",
    "lyapunov_bound", "nussbaum_budget", "plot_band", "plot_rate_effort", "load",
    "add_parser", "run", "Family", "family_rng", "load_family", "SIGNALS",
]

#: the times at which |x(t)| is reported (columns x_norm_1 ... x_norm_10)
NORM_TIMES = (1.0, 2.0, 5.0, 10.0)

QUANTITIES = {
    "theta_nominal": "nominal (congealed) value ell_theta of theta(t), length q",
    "theta_radius": "sup_t |theta(t) - theta_nominal| (Euclidean); Assumption 1 needs <= delta",
    "theta_omega": "angular frequency of the square wave sgn(sin(omega t + phase)) in theta(t)",
    "theta_phase": "phase of that square wave, rad",
    "b_offset": "b(t) = offset + amplitude sgn(sin(b_omega t)) cos(b_nu t)",
    "b_amplitude": "amplitude of b(t); Assumptions 2-3 need |amplitude| < |offset|",
    "b_omega": "switching frequency of b(t), rad/s",
    "b_nu": "frequency of the cosine in b(t), rad/s",
    "x0": "initial plant state, length n",
    "lam": "lambda, the guaranteed decay rate (> 0 for Theorems 1-2)",
    "delta": "the known radius delta of Assumption 1",
    "k": "gains k_i (a scalar: all equal)",
    "Gamma": "adaptation gain Gamma (a scalar: Gamma I)",
    "eps_psi": "damping weight epsilon_psi",
    "gamma_rho": "adaptation gain of rho_hat (Theorem 1, baseline)",
    "rho_hat0": "rho_hat(0), of the sign of b (Theorem 1, baseline)",
    "xi0": "xi(0) >= 0 (Nussbaum controllers)",
    "theta_hat0": "theta_hat(0)",
    "gamma_a": "adaptation gain of a_hat (Section III)",
    "a_hat0": "a_hat(0) (Section III)",
}
"""What a study can hold constant or vary, and what it means."""

SIGNALS = {
    "theta": "theta(t) of your own, length q (replaces theta_nominal, theta_radius, ...)",
    "b": "b(t) of your own, scalar (replaces b_offset, b_amplitude, ...)",
}
"""The signals of your own a study takes as constants or from a :class:`Family` (a function
of t, an adaptivebook signal, or an expression of t as text or sympy)."""


# ----------------------------------------------------------------------------- distributions
def _as_value(v, name: str = "value"):
    """A float, or a tuple of floats for vectors (hashable, picklable, comparable)."""
    from ..core.validation import check_no_coercion

    check_no_coercion(v, name)  # '0.6', True and 1j are not silently numbers
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a number or a flat list of numbers, got {v!r} "
                         f"({err})") from None
    if arr.ndim == 0:
        return float(arr)
    return tuple(float(a) for a in arr.ravel())


@dataclass(frozen=True)
class Uniform:
    """Uniform on ``[low, high)``; vectors give a box (``x0`` in a box).

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.apps.studies import Uniform
    >>> rng = np.random.default_rng(0)
    >>> 0 <= Uniform(0.0, 1.0).sample(rng) < 1
    True
    """

    low: float | tuple
    """The lower end (a vector: one per entry)."""
    high: float | tuple
    """The upper end, excluded (a vector: one per entry)."""

    def __post_init__(self):
        lo, hi = np.asarray(self.low, float), np.asarray(self.high, float)
        if lo.shape != hi.shape or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError(f"Uniform: low={self.low} and high={self.high} must be finite "
                             "and of the same shape")
        if np.any(hi < lo):
            raise ValueError(f"Uniform: high={self.high} must be >= low={self.low}")
        object.__setattr__(self, "low", _as_value(self.low))
        object.__setattr__(self, "high", _as_value(self.high))

    def sample(self, rng):
        """One draw from ``rng``."""
        v = rng.uniform(np.asarray(self.low), np.asarray(self.high))
        return _as_value(v)

    def support(self):
        """``(low, high)`` as arrays."""
        return np.asarray(self.low, float), np.asarray(self.high, float)


@dataclass(frozen=True)
class LogUniform:
    """Log-uniform on ``[low, high)`` with ``0 < low <= high`` (gains, Gamma).

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.apps.studies import LogUniform
    >>> rng = np.random.default_rng(0)
    >>> 1e-3 <= LogUniform(1e-3, 1e-1).sample(rng) < 1e-1
    True
    """

    low: float
    """The lower end (> 0)."""
    high: float
    """The upper end, excluded."""

    def __post_init__(self):
        if not (0 < self.low <= self.high < math.inf):
            raise ValueError(f"LogUniform needs 0 < low <= high < inf, got {self.low}, "
                             f"{self.high}")
        object.__setattr__(self, "low", float(self.low))
        object.__setattr__(self, "high", float(self.high))

    def sample(self, rng):
        """One draw from ``rng``."""
        return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))

    def support(self):
        """``(low, high)`` as arrays."""
        return np.asarray(self.low), np.asarray(self.high)


@dataclass(frozen=True)
class Choice:
    """One of ``values``, drawn with equal probability (e.g. the sign of ``b``).

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.apps.studies import Choice
    >>> Choice([-2.0, 2.0]).sample(np.random.default_rng(1)) in (-2.0, 2.0)
    True
    """

    values: tuple
    """The values to choose from."""

    def __post_init__(self):
        vals = tuple(_as_value(v) for v in self.values)
        if not vals:
            raise ValueError("Choice needs at least one value")
        object.__setattr__(self, "values", vals)

    def sample(self, rng):
        """One of `values`, drawn from ``rng``."""
        return self.values[int(rng.integers(len(self.values)))]

    def support(self):
        """The smallest and the largest of `values` (entry by entry)."""
        arr = np.asarray(self.values, float)
        return arr.min(axis=0), arr.max(axis=0)


@dataclass(frozen=True)
class Grid:
    """Deterministic values: the grids of a study form a Cartesian product over the runs.

    Run ``i`` takes grid point ``i mod (product size)``, the first grid varying
    fastest. A grid consumes no random numbers.

    Examples
    --------
    >>> from adaptivebook.apps.studies import Grid
    >>> Grid([0.3, 0.6, 1.0]).values
    (0.3, 0.6, 1.0)
    """

    values: tuple
    """The grid's values, in order."""

    def __post_init__(self):
        vals = tuple(_as_value(v, "Grid value") for v in self.values)
        if not vals:
            raise ValueError("Grid needs at least one value")
        sizes = sorted({np.size(v) for v in vals})
        if len(sizes) > 1:
            raise ValueError(f"Grid values must all have the same size, got sizes {sizes} in "
                             f"{list(vals)}")
        object.__setattr__(self, "values", vals)

    def support(self):
        """The smallest and the largest of `values` (entry by entry)."""
        arr = np.asarray(self.values, float)
        return arr.min(axis=0), arr.max(axis=0)


_DISTRIBUTIONS = (Uniform, LogUniform, Choice, Grid)


# ----------------------------------------------------------------------------- systems
@dataclass(frozen=True)
class System:
    """A strict-feedback system (1) given by state names and regressor strings.

    Examples
    --------
    >>> from adaptivebook.apps.studies import System
    >>> sysd = System(("x1", "x2"), (("0", "0"), ("x1", "x2")), name="wing")
    >>> sysd.build().q
    2
    """

    states: tuple
    """The state names, in order."""
    regressors: tuple
    """One row of regressor strings per state (the system's phi)."""
    name: str = "custom"
    """The system's name in tables and messages."""

    def __post_init__(self):
        states = tuple(self.states.split()) if isinstance(self.states, str) else tuple(
            str(s) for s in self.states)
        rows = tuple(tuple(str(e) for e in row) for row in self.regressors)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "regressors", rows)
        _check_regressor_text(states, rows)  # refused here, not in every run

    def build(self):
        """The :class:`~adaptivebook.model.systems.StrictFeedback` (cached per process)."""
        return _strict_feedback(self)


def _check_regressor_text(states, rows):
    """Every regressor string parses (without evaluation) in the state names."""
    import sympy as sp

    from ..core.expressions import parse
    from ..core.validation import InputError

    bad = [s for s in states if not s.isidentifier() or s.startswith("_")]
    if bad or len(set(states)) != len(states):
        raise InputError(f"System states {list(states)} must be distinct names like x1 "
                         f"(not {bad or 'repeated'})")
    if len(rows) != len(states):
        raise InputError(f"System regressors have {len(rows)} rows for {len(states)} states: "
                         "the plant (1) has one regressor row phi_i per state")
    names = {s: sp.Symbol(s) for s in states}
    for i, row in enumerate(rows):
        for e in row:
            parse(e, names, what=f"regressor {e!r} of row {i + 1} (phi_{i + 1})")


_LOCK = threading.RLock()


@functools.lru_cache(maxsize=32)
def _strict_feedback(desc: System):
    import sympy as sp

    from ..core.expressions import to_expr
    from ..model.systems import StrictFeedback

    with _LOCK:
        syms = sp.symbols(list(desc.states))
        loc = {str(s): s for s in syms}
        rows = [[to_expr(e, loc, what=f"regressor {e!r} of row {i + 1}") for e in row]
                for i, row in enumerate(desc.regressors)]
        return StrictFeedback(list(syms), rows, name=desc.name)


_BACKSTEPPING = ("AC", "Theorem1", "Theorem2")


def _section5_defaults():
    from . import paper  # the paper's numbers live in one place

    nom = tuple(float(v) for v in paper.THETA_NOMINAL)
    return dict(theta_nominal=nom, theta_radius=0.02 * float(np.linalg.norm(nom)),
                theta_omega=3.0, theta_phase=0.0, b_offset=-2.0, b_amplitude=0.2,
                b_omega=3.0, b_nu=1.0, x0=tuple(paper.X0), lam=paper.LAM, delta=paper.DELTA,
                k=1.0, Gamma=paper.GAMMA, eps_psi=paper.EPS_PSI, gamma_rho=paper.GAMMA_RHO,
                rho_hat0=paper.RHO_HAT0, xi0=paper.XI0, theta_hat0=0.0)


_GENERIC = dict(theta_radius=0.0, theta_omega=3.0, theta_phase=0.0, b_offset=1.0,
                b_amplitude=0.0, b_omega=3.0, b_nu=1.0, lam=0.5, delta=0.0, k=1.0, Gamma=1.0,
                eps_psi=1.0, gamma_rho=1.0, rho_hat0=1.0, xi0=0.0, theta_hat0=0.0)
_SCALAR = dict(theta_nominal=1.0, theta_omega=3.0, theta_phase=0.0, b_offset=1.0,
               b_amplitude=0.0, b_omega=3.0, b_nu=1.0, x0=1.5, lam=1.0, k=1.0, gamma_a=1.0,
               a_hat0=0.0)

EXAMPLES = {
    "section5": dict(system=System(("x1", "x2"), (("0", "0"), ("x1", "x2")), "wing rock"),
                     controllers=_BACKSTEPPING, defaults=_section5_defaults,
                     about="Section V: wing rock, the paper's settings"),
    "section3a": dict(system=System(("x",), (("x**2",),), "scalar"), controllers=("III-A",),
                      defaults=lambda: dict(_SCALAR, theta_radius=0.0, delta=0.0),
                      about="Section III-A: x' = u + a x^2, constant a (notebook 02)"),
    "section3b": dict(system=System(("x",), (("x**2",),), "scalar"), controllers=("III-B",),
                      defaults=lambda: dict(_SCALAR, theta_radius=0.5, delta=0.5),
                      about="Section III-B: a(t) = 1 (1 + 0.5 sgn sin 3t) (notebook 03)"),
    "section3c": dict(system=System(("x",), (("x**2",),), "scalar"), controllers=("III-C",),
                      defaults=lambda: dict(_SCALAR, theta_radius=0.5, delta=0.5, x0=1.0,
                                            b_amplitude=0.2, xi0=0.0),
                      about="Section III-C: unknown b(t) = 1 + 0.2 sgn(sin 3t) cos t "
                            "(notebook 04)"),
    "chain3": dict(system=System(("x1", "x2", "x3"), (("x1",), ("0",), ("0",)), "chain3"),
                   controllers=_BACKSTEPPING,
                   defaults=lambda: dict(_GENERIC, theta_nominal=1.0, theta_radius=0.2,
                                         delta=0.25, b_offset=-2.0, b_amplitude=0.2,
                                         rho_hat0=-0.3, lam=0.5, x0=(0.5, 0.0, 0.0)),
                   about="n = 3: x1' = theta x1 + x2, x2' = x3, x3' = b u (notebook 05)"),
}
"""The named examples: system, controllers, default constants."""


# ----------------------------------------------------------------------------- families
@dataclass(frozen=True)
class Family:
    """A sampled family of your own: each run's numbers and signals from a factory.

    ``factory(rng)`` (``by="rng"``: a ``numpy.random.Generator`` of the run,
    :func:`family_rng`) or ``factory(run)`` (``by="run"``: the run index) returns a
    dict of the run's quantities: any of :data:`QUANTITIES` (numbers: ``x0``,
    ``lam``, ...) and of :data:`SIGNALS` (``theta``, ``b``: a function of ``t``, an
    adaptivebook signal or an expression of ``t``). Its numbers become columns of
    the table. The factory must be a module-level function (a worker process
    unpickles it) and give the same dict for the same generator or run (the
    table is then the same on every executor).

    Examples
    --------
    >>> from adaptivebook.apps.studies import Family, family_rng
    >>> def draw(rng):
    ...     return {"x0": (float(rng.uniform(-1, 1)), 0.0)}
    >>> fam = Family(draw)
    >>> fam.values(family_rng(0, 3), 3) == fam.values(family_rng(0, 3), 3)
    True
    """

    factory: object
    """The run's numbers and signals: ``factory(rng)`` or ``factory(run)``."""
    by: str = "rng"
    """What the factory takes: ``"rng"`` (the run's Generator) or ``"run"`` (its index)."""

    def __post_init__(self):
        if not callable(self.factory):
            raise TypeError(f"family must be a callable factory(rng) or factory(run), got "
                            f"{type(self.factory).__name__}")
        if self.by not in ("rng", "run"):
            raise ValueError(f"by={self.by!r}: the factory takes 'rng' (a numpy Generator) "
                             "or 'run' (the run index)")

    def __reduce__(self):
        # by reference where pickle can (a module's function); by value (cloudpickle, of the
        # [dask] extra) for a script's function (a spawned worker has no such __main__) and
        # for one pickle cannot find again (a notebook's, a console's)
        import pickle

        main = getattr(self.factory, "__module__", None) == "__main__"
        by_value = main
        if not main:
            try:
                pickle.dumps(self.factory)
            except (pickle.PicklingError, AttributeError, TypeError):
                by_value = True
        if by_value:
            try:
                import cloudpickle
            except ImportError:
                if main:  # by reference: forked workers share the script's __main__
                    return (Family, (self.factory, self.by))
                raise TypeError(
                    f"the family's factory {getattr(self.factory, '__qualname__', '?')} cannot "
                    "be sent to worker processes: define it at the top level of a module (or "
                    "install cloudpickle, which pickles it by value), or use "
                    "executor='serial'") from None
            return (_family_by_value, (cloudpickle.dumps(self.factory), self.by))
        return (Family, (self.factory, self.by))

    def values(self, rng, run: int) -> dict:
        """The factory's dict for one run, its names checked."""
        out = self.factory(rng if self.by == "rng" else int(run))
        if not isinstance(out, dict):
            raise TypeError(f"the family's factory returned {type(out).__name__}: it must "
                            "return a dict of the run's quantities (e.g. {'theta': f, "
                            "'x0': (1.0, 0.0)})")
        unknown = [k for k in out if k not in QUANTITIES and k not in SIGNALS]
        if unknown:
            raise ValueError(f"family: unknown quantities {unknown}; known: "
                             f"{sorted(QUANTITIES) + sorted(SIGNALS)}")
        return out


def _family_by_value(data: bytes, by: str) -> Family:
    import pickle

    return Family(pickle.loads(data), by)


def family_rng(seed: int, run: int) -> np.random.Generator:
    """The generator a :class:`Family` gets in run ``run``: its own stream, apart from
    :func:`run_rng`'s (a family added to a study leaves its ``vary`` draws as they were).

    Examples
    --------
    >>> from adaptivebook.apps.studies import family_rng, run_rng
    >>> family_rng(0, 1).random() != run_rng(0, 1).random()
    True
    """
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(run), 0)))


def _family_split(values: dict) -> tuple[dict, dict]:
    """``(numbers, signals)`` of a family's dict (numbers as :func:`_as_value` keeps them)."""
    nums, sigs = {}, {}
    for k, v in values.items():
        if k in SIGNALS:
            sigs[k] = v
        else:
            nums[k] = _as_value(v, f"family[{k!r}]")
    return nums, sigs


def _own_signals(p: dict, q: int, tf: float) -> dict:
    """``p`` with its signals of your own (``theta``, ``b``) as adaptivebook signals, and
    the numbers the run's checks and bounds read (theta's nominal and radius, b's range as
    ``b_offset +- b_amplitude``) derived from them on ``[0, tf]``."""
    from ..model.signals import as_signal

    if "theta" not in p and "b" not in p:
        return p
    p = dict(p)
    try:
        return _derived(p, q, tf, as_signal)
    except InputError as err:  # raised by _signals, inside the run (recorded as failed)
        p["_refused"] = err
        return p


def _derived(p, q, tf, as_signal):
    if "theta" in p:
        th = as_signal(p["theta"], "theta", q)
        p["theta"] = th
        p["theta_nominal"] = tuple(float(v) for v in th.nominal)
        p["theta_radius"] = th.radius(None, 0.0, tf)
    if "b" in p:
        b = as_signal(p["b"], "b", 1)
        vals = b.values(b.sample_grid(0.0, tf))[0]
        lo, hi = float(vals.min()), float(vals.max())
        if lo <= 0 <= hi:
            raise InputError(f"b(t) of your own ranges over [{lo:g}, {hi:g}] on [0, {tf:g}] s, "
                             "which contains 0: Assumptions 2-3 need b(t) of one sign and "
                             "bounded away from zero")
        p["b"] = b
        p["b_offset"], p["b_amplitude"] = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return p


# ----------------------------------------------------------------------------- the study
def run_rng(seed: int, run: int) -> np.random.Generator:
    """The generator of run ``run``: ``default_rng(SeedSequence(seed).spawn(runs)[run])``.

    Built directly from the spawn key, so it costs the same for run 0 and run 10^6.

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.apps.studies import run_rng
    >>> a = run_rng(7, 3).random()
    >>> b = np.random.default_rng(np.random.SeedSequence(7).spawn(5)[3]).random()
    >>> a == b
    True
    """
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(run),)))


@dataclass(frozen=True, eq=True)
class Study:
    """A picklable description of a parameter study.

    Parameters
    ----------
    system : str or System
        A key of :data:`EXAMPLES` (``"section5"``, ``"section3a"``, ``"section3b"``,
        ``"section3c"``, ``"chain3"``) or a :class:`System`.
    controllers : sequence of str, optional
        Default: all of the example's (``"AC"``, ``"Theorem1"``, ``"Theorem2"`` for
        backstepping systems; ``"III-A"``, ``"III-B"``, ``"III-C"`` for Section III).
    constants : dict, optional
        Overrides of the example's constants (names in :data:`QUANTITIES`).
    vary : dict, optional
        Each varied quantity's name mapped to a ``Uniform``, ``LogUniform``, ``Choice``
        or ``Grid``; drawn in this order.
    runs : int
        Number of runs (each run simulates every controller with the same draw).
    seed : int
        Seed of the whole study.
    tf : float
        Horizon, s.
    sim : dict, optional
        Keyword arguments for :func:`~adaptivebook.sim.simulator.simulate` (``rtol``, ...).
    trace_points : int
        Samples of :math:`|x(t)|` kept per run on ``linspace(0, tf, trace_points)``.
    check_assumptions : bool
        Refuse, before any run, constants and supports that break the paper's
        assumptions (Assumption 1: ``theta_radius`` at most ``delta``; Assumptions 2-3:
        ``abs(b_amplitude) < abs(b_offset)``, a fixed sign of :math:`b`; Theorem 1's known
        direction). ``False`` lets such runs happen (and fail or warn, recorded).
    family : Family or callable, optional
        Your own sampled family (:class:`Family`; a plain callable is
        ``Family(callable)``, called with the run's generator): each run's
        ``theta``, ``b``, ``x0`` and constants. ``constants`` may hold ``theta``
        and ``b`` of your own too (the same signal in every run).

    Raises
    ------
    ValueError
        Unknown quantity names or controllers, wrong sizes, broken assumptions.

    Examples
    --------
    >>> from adaptivebook.apps.studies import default_study
    >>> import pickle
    >>> st = default_study(runs=10, seed=1)
    >>> pickle.loads(pickle.dumps(st)) == st
    True
    >>> sorted(st.draw(0))[:3]
    ['b_amplitude', 'b_offset', 'theta_omega']
    """

    system: str | System = "section5"
    """A key of `EXAMPLES` or a `System`."""
    controllers: tuple | None = None
    """The controllers to run (``None``: all of the example's)."""
    constants: dict = field(default_factory=dict)
    """Overrides of the example's constants (names in `QUANTITIES`)."""
    vary: dict = field(default_factory=dict)
    """Each varied quantity -> a ``Uniform``, ``LogUniform``, ``Choice`` or ``Grid``."""
    runs: int = 100
    """Number of runs (each run simulates every controller with the same draw)."""
    seed: int = 0
    """Seed of the whole study."""
    tf: float = 10.0
    """Horizon, s."""
    sim: dict = field(default_factory=dict)
    """Keyword arguments for `simulate` (``rtol``, ...)."""
    trace_points: int = 201
    """Samples of the state norm kept per run on ``linspace(0, tf, trace_points)``."""
    check_assumptions: bool = True
    """Refuse, before any run, constants that break the paper's assumptions."""
    family: object = None
    """A :class:`Family` of your own: each run's sampled numbers and signals (``None``: none)."""

    def __post_init__(self):
        ex = self.example
        ctrls = tuple(ex["controllers"] if self.controllers is None else self.controllers)
        # the example's own, or a registered law of your own that a study can build (the
        # paper's laws belong to the examples whose constants they read)
        bad = [c for c in ctrls if c not in ex["controllers"]
               and (c not in _registry.LAWS or _registry.LAWS[c].study is None
                    or any(c in e["controllers"] for e in EXAMPLES.values()))]
        if bad or not ctrls:
            raise ValueError(f"controllers {bad or ctrls} are not available for {self.label}: "
                             f"choose from {list(ex['controllers'])}")
        object.__setattr__(self, "controllers", ctrls)
        for what in ("constants", "vary"):
            own = SIGNALS if what == "constants" else {}
            unknown = [k for k in getattr(self, what) if k not in QUANTITIES and k not in own]
            if unknown:
                raise ValueError(f"{what}: unknown quantities {unknown}; known: "
                                 f"{sorted(QUANTITIES)}"
                                 + (f" and your own signals {sorted(SIGNALS)}" if own else "")
                                 + ("; a family of signals of your own: family=Family(...)"
                                    if any(k in SIGNALS for k in unknown) else ""))
        object.__setattr__(self, "constants",
                           {k: (v if k in SIGNALS else _as_value(v, f"constants[{k!r}]"))
                            for k, v in self.constants.items()})
        if self.family is not None and not isinstance(self.family, Family):
            object.__setattr__(self, "family", Family(self.family))
        for k, d in self.vary.items():
            if not isinstance(d, _DISTRIBUTIONS):
                raise TypeError(f"vary[{k!r}] must be Uniform, LogUniform, Choice or Grid, "
                                f"got {type(d).__name__}")
        object.__setattr__(self, "vary", dict(self.vary))
        from ..core.validation import check_flag, check_int, check_real

        object.__setattr__(self, "runs", check_int(self.runs, "runs", 1))
        object.__setattr__(self, "seed", check_int(self.seed, "seed", 0))
        tf = check_real(self.tf, "tf")
        if not tf > 0:
            raise ValueError(f"tf={self.tf} must be finite and > 0")
        object.__setattr__(self, "tf", tf)
        object.__setattr__(self, "trace_points",
                           check_int(self.trace_points, "trace_points", 2, 100_000))
        object.__setattr__(self, "check_assumptions",
                           check_flag(self.check_assumptions, "check_assumptions"))
        object.__setattr__(self, "sim", _check_sim(self.sim))
        base = self.base()
        if self.family is not None:  # its names and values checked once, before any run
            nums, sigs = self._family(0)
            base.update(nums)
            base.update(sigs)
        if any(k in base for k in SIGNALS):  # run 0's signals: the checks read their numbers
            base = _own_signals(base, len(self.example["system"].regressors[0]), self.tf)
            if "_refused" in base:
                raise base["_refused"]
        missing = [k for k in ("theta_nominal", "x0") if k not in base and k not in self.vary]
        if missing:
            raise ValueError(f"constants {missing} are required for a custom system")
        base = {k: v for k, v in base.items() if k not in SIGNALS}
        self._check_sizes(base)
        self._check_constants(base)
        if self.check_assumptions:
            self._check_supports(base)

    # -- description ---------------------------------------------------------
    @property
    def example(self) -> dict:
        """The example's system, controllers and default constants (a custom `System`: generic
        ones).
        """
        if isinstance(self.system, System):
            return dict(system=self.system, controllers=_BACKSTEPPING, defaults=lambda: _GENERIC,
                        about=f"custom system {self.system.name}")
        if self.system not in EXAMPLES:
            raise ValueError(f"system={self.system!r}: unknown example; choose from "
                             f"{sorted(EXAMPLES)} or give an adaptivebook.apps.studies.System")
        return EXAMPLES[self.system]

    @property
    def label(self) -> str:
        """The system's name: the example's key or the `System`'s name."""
        return self.system if isinstance(self.system, str) else self.system.name

    def base(self) -> dict:
        """The example's constants with this study's overrides."""
        out = dict(self.example["defaults"]())
        out.update(self.constants)
        return out

    def grid_size(self) -> int:
        """Number of points of the grids' Cartesian product (1 without grids)."""
        return int(np.prod([len(d.values) for d in self.vary.values() if isinstance(d, Grid)]))

    def draw(self, run: int) -> dict:
        """The varied quantities of run ``run`` (from the seed and ``run`` alone): the
        ``vary`` draws, then the numbers of the :class:`Family` (its signals: :meth:`params`)."""
        out = self._vary_draws(run)
        if self.family is not None:
            out.update(self._family(run)[0])
        return out

    def _family(self, run: int) -> tuple[dict, dict]:
        """``(numbers, signals)`` the family gives run ``run``."""
        return _family_split(self.family.values(family_rng(self.seed, run), run))

    def _vary_draws(self, run: int) -> dict:
        if not 0 <= run < self.runs:
            raise IndexError(f"run={run} is outside 0..{self.runs - 1}")
        rng = run_rng(self.seed, run)
        out, rest = {}, run % self.grid_size()
        for name, d in self.vary.items():
            if isinstance(d, Grid):
                out[name] = d.values[rest % len(d.values)]
                rest //= len(d.values)
            else:
                out[name] = d.sample(rng)
        return out

    def params(self, run: int) -> dict:
        """All quantities of run ``run``: constants, then its draws, then its family's
        (signals of your own as adaptivebook signals, with the numbers derived from them)."""
        p = self.base()
        p.update(self._vary_draws(run))
        if self.family is not None:
            nums, sigs = self._family(run)
            p.update(nums)
            p.update(sigs)
        return _own_signals(p, len(self.example["system"].regressors[0]), self.tf)

    # -- checks ----------------------------------------------------------------
    def _range(self, base, name):
        if name in self.vary:
            lo, hi = self.vary[name].support()
            return np.asarray(lo, float), np.asarray(hi, float)
        v = np.asarray(base[name], float)
        return v, v

    def _check_constants(self, base):
        """Every design constant at the ends of its range, as the controllers check it."""
        from ..core.validation import check_positive
        from ..laws import base as law

        sysd = self.example["system"]
        n, q = len(sysd.states), len(sysd.regressors[0])
        for name in ("lam", "delta", "k", "Gamma", "eps_psi", "gamma_rho", "xi0", "gamma_a"):
            if name not in base and name not in self.vary:
                continue
            for end in self._range(base, name):
                v = end.tolist() if end.size > 1 else float(end.ravel()[0])
                label = f"{name} (constants or vary)"
                if name == "lam":
                    law.check_lam(v, allow_zero=True, name=label)
                elif name == "delta":
                    law.check_delta(v, label)
                elif name == "k":
                    if isinstance(sysd, System) or self.label not in (
                            "section3a", "section3b", "section3c"):
                        law.check_gains(v, n, label)
                    else:
                        check_positive(v, label, "k > 0 in (u3.1)-(u3.3.1)")
                elif name == "Gamma" and q and (isinstance(sysd, System) or not
                                                self.label.startswith("section3")):
                    law.check_gamma(v, q, label)
                elif name in ("eps_psi", "gamma_rho", "gamma_a"):
                    check_positive(v, label, "an adaptation gain or weight")
                elif name == "xi0":
                    law.check_xi0(v, label)

    def _check_sizes(self, base):
        sysd = self.example["system"]
        n, q = len(sysd.states), len(sysd.regressors[0])
        for name, size in (("x0", n), ("theta_nominal", q), ("theta_hat0", q)):
            if name not in base and name not in self.vary:
                continue
            lo, _ = self._range(base, name)
            if lo.size not in (size,) and not (lo.size == 1 and name == "theta_hat0"):
                raise ValueError(f"{name} has {lo.size} entries, {self.label} needs {size}")
        lo_k, _ = self._range(base, "k") if "k" in base else (np.ones(1), None)
        if lo_k.size not in (1, n):
            raise ValueError(f"k has {lo_k.size} entries: give one gain or n = {n}")

    def _check_supports(self, base):
        r_lo, r_hi = self._range(base, "theta_radius")
        d_lo, _ = self._range(base, "delta")
        if float(r_lo.min()) < 0:
            raise ValueError("theta_radius must be >= 0 (it is a distance)")
        if float(r_hi.max()) > float(d_lo.min()) * (1 + 1e-12):
            raise ValueError(
                f"theta_radius reaches {float(r_hi.max()):.4g} > delta = {float(d_lo.min()):.4g}: "
                "Assumption 1 (theta(t) within the known radius delta of ell_theta) is broken; "
                "pass check_assumptions=False to study that on purpose")
        a_lo, a_hi = self._range(base, "b_amplitude")
        amp = max(abs(float(a_lo)), abs(float(a_hi)))
        d = self.vary.get("b_offset")
        if isinstance(d, (Grid, Choice)):  # each value is one run's b: check each
            offsets = [float(v) for v in d.values]
        else:
            o_lo, o_hi = self._range(base, "b_offset")
            if float(o_lo) <= 0 <= float(o_hi):
                raise ValueError(
                    f"b_offset ranges over [{float(o_lo):g}, {float(o_hi):g}], which contains 0: "
                    "Assumptions 2-3 need b(t) of one sign and bounded away from zero")
            offsets = [float(o_lo), float(o_hi)]
        if amp >= min(abs(o) for o in offsets):
            raise ValueError(
                f"|b_amplitude| reaches {amp:g} >= |b_offset| = {min(abs(o) for o in offsets):g}: "
                "b(t) would reach zero (Assumptions 2-3 need |b(t)| >= b_min > 0)")
        signs = {1.0 if o > 0 else -1.0 for o in offsets}
        laws = [_registry.get(c) for c in self.controllers]
        if any(e.known_direction for e in laws):
            r0_lo, r0_hi = self._range(base, "rho_hat0")
            r_signs = {float(np.sign(float(r0_lo))), float(np.sign(float(r0_hi)))}
            if len(signs) > 1 or r_signs != signs:
                raise ValueError(
                    f"sgn b in {sorted(signs)} but rho_hat0 in [{float(r0_lo):g}, "
                    f"{float(r0_hi):g}]: "
                    f"{', '.join(e.title for e in laws if e.known_direction)} need the known "
                    "control direction (Assumption 2); use only Theorem2 when the sign of b "
                    "varies")
        if any(e.b_is_one for e in laws) and not (set(offsets) == {1.0} and amp == 0.0):
            raise ValueError(f"{', '.join(e.title for e in laws if e.b_is_one)} assume b = 1 "
                             "(b_offset = 1, b_amplitude = 0)")
        if any(e.needs_lam for e in laws):
            lam_lo, _ = self._range(base, "lam")
            if float(lam_lo.min()) <= 0:
                raise ValueError(f"lam must be > 0 for "
                                 f"{', '.join(e.title for e in laws if e.needs_lam)} "
                                 "(s_i = e^(lambda t) z_i)")

    def __repr__(self):
        vary = ", ".join(self.vary) or "nothing"
        return (f"Study({self.label}, controllers={list(self.controllers)}, runs={self.runs}, "
                f"seed={self.seed}, tf={self.tf:g}, varying {vary})")


def default_study(runs: int = 200, seed: int = 0, tf: float = 10.0) -> Study:
    r"""The CLI's study: Section V, all three controllers, within the paper's assumptions.

    Varies the switching amplitude of :math:`\theta(t)` (its radius, up to
    ``delta``), its frequency and phase, the offset and amplitude of :math:`b(t)`
    within Assumption 2 (:math:`b < 0`, :math:`|b| \ge 1.5 - 0.5 = 1`) and
    :math:`x(0)` in :math:`[-1.5, 1.5] \times [-3, 3]`.

    Examples
    --------
    >>> from adaptivebook.apps.studies import default_study
    >>> default_study(runs=5).vary["x0"]
    Uniform(low=(-1.5, -3.0), high=(1.5, 3.0))
    """
    from . import paper

    return Study("section5", runs=runs, seed=seed, tf=tf, vary={
        "theta_radius": Uniform(0.0, paper.DELTA),
        "theta_omega": Uniform(1.0, 6.0),
        "theta_phase": Uniform(0.0, 2 * math.pi),
        "b_offset": Uniform(-3.0, -1.5),
        "b_amplitude": Uniform(0.0, 0.5),
        "x0": Uniform((-1.5, -3.0), (1.5, 3.0)),
    })


# ----------------------------------------------------------------------------- one run
def _run_errors():
    """What a run may raise and the study records as a failed run: the library's own errors.

    ``SimulationError`` (the solver, a signal or a gain broke down), ``InputError``
    (a drawn constant or signal refused, naming the parameter and the paper's
    assumption), and the numerical ones (``FloatingPointError`` with
    ``NussbaumOverflowError``, ``OverflowError``, ``LinAlgError``). Anything else, a
    plain ``ValueError`` (e.g. numpy's "operands could not be broadcast"),
    ``TypeError``, ``ZeroDivisionError``, ``KeyError``..., is a programming error,
    in the library or in the caller's code: it propagates (with a note naming the
    run), never recorded as if the run had failed.
    """
    from ..core.validation import InputError
    from ..sim.simulator import SimulationError

    return (SimulationError, InputError, FloatingPointError, OverflowError,
            np.linalg.LinAlgError)


def _reason(err) -> str:
    """The ``reason`` of a failed run: the error's class and message.

    An ``InputError`` is the library's ``ValueError`` (``InputTypeError`` its
    ``TypeError``): recorded under that name, as the refusals always were.
    """
    from ..core.validation import InputError, InputTypeError

    name = type(err).__name__
    if type(err) is InputTypeError:
        name = "TypeError"
    elif type(err) is InputError:
        name = "ValueError"
    return f"{name}: {err}"[:400]


STUDIES_EXTRA = 'pip install "adaptivebook[studies]"'


def _require_extra(what: str, modules=("pandas", "pyarrow")) -> None:
    """Refuse at once, naming the extra and its install line, when pandas/pyarrow are missing."""
    import importlib.util

    missing = []
    for mod in modules:
        try:
            found = importlib.util.find_spec(mod) is not None
        except (ImportError, ValueError):  # a broken or half-removed installation
            found = False
        if not found:
            missing.append(mod)
    if missing:
        raise ImportError(
            f"{what} needs {' and '.join(missing)}, from the optional [studies] extra "
            f"(pandas, pyarrow, tqdm): {STUDIES_EXTRA}", name=missing[0])


def _signals(p, controller=None):
    """theta(t) and b(t) of one run, with the per-run checks of Assumptions 1-3."""
    theta, b, caught = _built_signals(p)
    for w in caught:  # the construction's warnings, as if it ran here
        warnings.warn(w.message, w.category, stacklevel=2)
    return _checked_signals(theta, b, p, controller)


def _built_signals(p):
    """``(theta, b, caught)``: one run's signals, built once for all its controllers.

    ``theta`` or ``b`` is the exception its construction raised, raised again by
    :func:`_checked_signals` for each controller in the order the checks always ran
    (theta, Assumption 1's warning, the control direction, b); ``caught`` holds the
    warnings of the construction (each controller's row records them).
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            theta = _theta_of(p)
        except Exception as err:  # noqa: BLE001 - raised again in every run (a row or a note)
            return err, None, []
        try:
            b = _b_of(p)
        except Exception as err:  # noqa: BLE001 - raised again after the direction check
            b = err
    return theta, b, list(caught)


def _theta_of(p):
    from ..model.signals import Constant, Switching

    if "_refused" in p:  # a signal of your own that breaks an assumption in this run
        raise p["_refused"]
    nom = np.atleast_1d(np.asarray(p["theta_nominal"], float))
    radius = float(p["theta_radius"])
    if "theta" in p:  # a theta(t) of your own (Study.params made it a signal)
        theta = p["theta"]
    elif radius == 0:
        theta = Constant(nom)
    else:
        norm = float(np.linalg.norm(nom))
        if norm == 0:
            from ..core.validation import InputError

            raise InputError("theta_radius > 0 needs a nonzero theta_nominal (the switching "
                             "is relative to it)")
        theta = Switching(nom, relative=radius / norm, omega=float(p["theta_omega"]),
                          phase=float(p["theta_phase"]))
    if radius > float(p.get("delta", 0.0)) * (1 + 1e-12):
        warnings.warn(f"theta_radius={radius:.4g} > delta={p.get('delta', 0.0):g}: Assumption 1 "
                      "is broken and the Lyapunov argument no longer holds", stacklevel=3)
    return theta


def _b_of(p):
    from ..model.signals import Constant, wingrock_b

    off, amp = float(p["b_offset"]), float(p["b_amplitude"])
    if "b" in p:  # a b(t) of your own
        return p["b"]
    return Constant(off) if amp == 0 else wingrock_b(offset=off, amplitude=amp,
                                                      omega=float(p["b_omega"]),
                                                      nu=float(p["b_nu"]))


def _checked_signals(theta, b, p, controller):
    """The signals of :func:`_built_signals` for ``controller``: its errors raised, and the
    known control direction checked (Assumption 2)."""
    if isinstance(theta, BaseException):
        raise theta
    off, amp = float(p["b_offset"]), float(p["b_amplitude"])
    entry = _registry.get(controller) if controller is not None else None
    if entry is not None and entry.known_direction and off * float(p["rho_hat0"]) <= 0 and abs(
            amp) < abs(off):
        from ..core.validation import InputError

        raise InputError(
            f"sgn b = {math.copysign(1, off):+g} but rho_hat0 = {p['rho_hat0']:g}: "
            f"{entry.title} needs the true control direction (Assumption 2); use Theorem2 "
            "when it is unknown")
    if isinstance(b, BaseException):
        raise b
    return theta, b


def _controller(name, system, p):
    """The controller ``name`` (a registered law) from the run's constants ``p``."""
    entry = _registry.get(name)
    if entry.study is None:
        raise ValueError(f"{entry.title} ({name!r}) cannot be built from a study's constants")
    with _LOCK:  # designs are cached on the (shared) system object
        return entry.study(system, p)


#: controllers built for a study's runs, by content: (law entry, system, the values of the
#: constants its factory reads) -> (controller, warnings of its construction). A controller
#: is immutable in use (its params are frozen, its caches keyed by value), so runs with the
#: same constants share one; each run's plant carries its own signals.
_CONTROLLERS: dict = {}
_CONTROLLERS_MAX = 16


def _content(v):
    """A key equal only for equal values of the same type (``-0.0`` is not ``0.0``), or
    ``None`` for a value not known to be plain data."""
    if isinstance(v, float):
        return (type(v).__name__, v.hex())
    if isinstance(v, (bool, int, str)):
        return (type(v).__name__, v)
    if isinstance(v, tuple):
        parts = tuple(_content(x) for x in v)
        return None if any(x is None for x in parts) else ("tuple", parts)
    return None


def _controller_key(entry, desc, p):
    """The cache key of a run's controller, or ``None`` (built afresh: a law of your own
    that does not declare what it reads, or a constant that is not plain data)."""
    if entry.study_reads is None:
        return None
    parts = []
    for name in entry.study_reads:
        c = _content(p[name]) if name in p else ("missing",)
        if c is None:
            return None
        parts.append((name, c))
    return (entry, desc, tuple(parts))


def _shared_controller(name, desc, system, p):
    """``(controller, caught)``: :func:`_controller`, shared by runs of equal constants
    (``caught``: the warnings its construction gave, recorded in every such run)."""
    entry = _registry.get(name)
    try:
        key = _controller_key(entry, desc, p)
        hash(key)
    except TypeError:
        key = None
    with _LOCK:
        hit = _CONTROLLERS.get(key) if key is not None else None
        if hit is not None:
            return hit
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ctrl = _controller(name, system, p)
        hit = (ctrl, list(caught))
        if key is not None:
            if len(_CONTROLLERS) >= _CONTROLLERS_MAX:
                _CONTROLLERS.pop(next(iter(_CONTROLLERS)))
            _CONTROLLERS[key] = hit
        return hit


def nussbaum_budget(v0: float, b_lo: float, b_hi: float, xi0: float = 0.0, nussbaum=None,
                    step: float = 1e-4) -> tuple[float, float]:
    r""":math:`(\max G, \xi_\mathrm{bound})` of Lemma 1's argument, computed.

    .. math::

        G(\xi) = \int_{\xi_0}^{\xi}
                 \left(1 + \max_{b \in [b_\mathrm{lo}, b_\mathrm{hi}]} b\, N(s)\right) ds

    bounds :math:`\int (b N + 1) \dot\xi \, dt` because :math:`\dot\xi \ge 0`;
    :math:`V \ge 0` keeps :math:`\xi` below :math:`\xi_\mathrm{bound}`, the first
    :math:`\xi` with :math:`G(\xi) = -v_0` (:math:`v_0` = ``v0``), so
    :math:`V(t) \le v_0 + \max_{[\xi_0, \xi_\mathrm{bound}]} G`. Returns ``(inf, inf)``
    when :math:`G` never reaches :math:`-v_0` before :math:`N` overflows.

    Examples
    --------
    >>> from adaptivebook.apps.studies import nussbaum_budget
    >>> g, xb = nussbaum_budget(1.0, -2.2, -1.8)
    >>> bool(0 < g < 1 and 0 < xb < 3.1416)
    True
    """
    from ..model.nussbaum import sin_exp

    N = sin_exp if nussbaum is None else nussbaum
    if b_lo <= 0 <= b_hi:
        from ..core.validation import InputError

        raise InputError(f"b in [{b_lo:g}, {b_hi:g}] contains 0 (Assumption 3)")
    grid = _budget_grid(N, float(xi0), step)
    return grid.budget(v0, b_lo, b_hi)


def _budget_blocks(N, v0, b_lo, b_hi, step, start, g_max=0.0, g_end=0.0):
    """:func:`nussbaum_budget`'s loop from ``start`` on (with the running ``max G`` and ``G``):
    block by block, as it always ran, stopping as soon as :math:`G` reaches :math:`-v_0`."""
    block = 2000 * step
    while start < N.xi_max - step:
        xs = start + step * np.arange(int(min(block, N.xi_max - step - start) / step) + 1)
        Nx = N.many(xs)
        f = 1.0 + np.where(Nx >= 0, b_hi * Nx, b_lo * Nx)
        G = g_end + np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * step)])
        below = np.flatnonzero(G <= -v0)
        if below.size:
            j = int(below[0])
            return max(g_max, float(G[: j + 1].max())), float(xs[j])
        g_max, g_end, start = max(g_max, float(G.max())), float(G[-1]), float(xs[-1])
        if not math.isfinite(g_end):
            break
    return math.inf, math.inf


class _BudgetGrid:
    r"""The blocks of :func:`_budget_blocks` (its ``xs`` and :math:`N(xs)`), kept for one
    ``(N, xi0, step)`` and shared by every run: what a run adds is its own :math:`b` range
    and :math:`v_0`.

    A run's :math:`G` comes from the kept blocks by the very operations of the loop,
    eight blocks at a time (the element-wise ones are the same, the running sums are
    sequential in both), so its numbers are the loop's to the last bit. Anything out of
    the ordinary goes to the loop itself, which then behaves as it always did: a block
    where :math:`N` raises or sets a floating-point flag ends the kept blocks (the loop
    computes it, and raises or warns, in every run), and so does the size limit; a group
    whose arithmetic sets a flag (an overflow of :math:`b N`) is redone by the loop.
    """

    ROWS = 8  # blocks per group (16 000 samples)
    MAX_POINTS = 1_000_000  # per grid (16 MB with xs): past it, the loop computes on

    def __init__(self, N, xi0: float, step: float):
        self.N, self.step, self.xi0 = N, step, xi0
        self.start = xi0  # the next block's first xi (the loop's ``start``)
        self.closed = False  # no more kept blocks: the loop takes over from ``start``
        self.groups = []  # (XS, NX, start after the group), rows of one length, in order
        self.points = 0
        self.lock = threading.Lock()

    def _extend(self) -> bool:
        """Keep the next group of blocks; ``False`` when there is none to keep."""
        N, step = self.N, self.step
        rows, start = [], self.start
        while len(rows) < self.ROWS and start < N.xi_max - step and not self.closed:
            xs = start + step * np.arange(int(min(2000 * step, N.xi_max - step - start) / step)
                                          + 1)
            if rows and xs.size != rows[0][0].size:
                break  # the last, shorter block: a group of its own
            try:
                with np.errstate(all="raise"):
                    Nx = N.many(xs)
            except Exception:  # noqa: BLE001 - the loop computes this block in each run
                self.closed = True
                break
            rows.append((xs, Nx))
            start = float(xs[-1])
            if self.points + len(rows) * xs.size > self.MAX_POINTS:
                self.closed = True
        if not rows:
            self.closed = True
            return False
        XS, NX = np.vstack([r[0] for r in rows]), np.vstack([r[1] for r in rows])
        pos = NX >= 0
        for a in (XS, NX, pos):
            a.setflags(write=False)
        self.groups.append((XS, NX, pos, start))
        self.points += XS.size
        self.start = start
        return True

    def _group(self, k: int):
        if k < len(self.groups):
            return self.groups[k]
        with self.lock:
            while k >= len(self.groups) and not self.closed:
                self._extend()
            return self.groups[k] if k < len(self.groups) else None

    def budget(self, v0, b_lo, b_hi) -> tuple[float, float]:
        g_max, g_end, start, step, k = 0.0, 0.0, self.xi0, self.step, 0
        while True:
            group = self._group(k)
            if group is None:  # past the kept blocks: the loop, from where they end
                return _budget_blocks(self.N, v0, b_lo, b_hi, step, start, g_max, g_end)
            XS, NX, pos, after = group
            try:
                with np.errstate(all="raise"):
                    f = np.where(pos, b_hi, b_lo)  # 1 + (b_hi N where N >= 0, else b_lo N)
                    np.multiply(f, NX, out=f)
                    np.add(f, 1.0, out=f)
                    c = f[:, 1:] + f[:, :-1]  # the trapezoids, then their running sums
                    np.multiply(0.5, c, out=c)
                    np.multiply(c, step, out=c)
                    np.cumsum(c, axis=1, out=c)
                    ends = np.cumsum(np.concatenate(([g_end], c[:-1, -1])))  # G at each start
                    np.add(ends[:, None], c, out=c)  # G after each start: G = ends, then c
                    lows, tops = c.min(axis=1), c.max(axis=1)
            except FloatingPointError:  # e.g. b N overflows: these blocks as the loop does
                return _budget_blocks(self.N, v0, b_lo, b_hi, step, start, g_max, g_end)
            hit = np.flatnonzero((ends <= -v0) | (lows <= -v0))
            first = int(hit[0]) if hit.size else len(ends)
            for i in range(first):
                g_max = max(g_max, float(max(ends[i], tops[i])))
            if hit.size:
                if ends[first] <= -v0:
                    return max(g_max, float(ends[first])), float(XS[first, 0])
                j = int(np.argmax(c[first] <= -v0))  # G[first, j + 1], the first at -v0
                return (max(g_max, float(max(ends[first], c[first, : j + 1].max()))),
                        float(XS[first, j + 1]))
            g_end, start, k = float(c[-1, -1]), after, k + 1


#: the kept blocks of the Nussbaum budget, by (N's class and content, xi0, step)
_BUDGET_GRIDS: dict = {}
_BUDGET_GRIDS_MAX = 4


def _budget_grid(N, xi0: float, step: float) -> _BudgetGrid:
    key = (type(N).__module__, type(N).__qualname__, N.key(), float(xi0).hex(),
           type(step).__name__, float(step).hex())
    with _LOCK:
        grid = _BUDGET_GRIDS.get(key)
        if grid is None:
            if len(_BUDGET_GRIDS) >= _BUDGET_GRIDS_MAX:
                _BUDGET_GRIDS.pop(next(iter(_BUDGET_GRIDS)))
            grid = _BUDGET_GRIDS[key] = _BudgetGrid(N, xi0, step)
        return grid


def _ell_b(p) -> float:
    """The value of b closest to zero that the run's b(t) allows (so the proof's
    :math:`\\Delta_b \\hat\rho \\ge 0`), known from ``b_offset``, ``b_amplitude``."""
    off, amp = float(p["b_offset"]), abs(float(p["b_amplitude"]))
    return off - math.copysign(amp, off)


def _congealed(law, p) -> dict:
    """``l_theta`` (and ``l_b`` for a law that estimates 1/b) of the run's constants."""
    kw = {"l_theta": np.atleast_1d(np.asarray(p["theta_nominal"], float))}
    if "rho_hat" in law.states:
        kw["l_b"] = _ell_b(p)
    return kw


def lyapunov_bound(name: str, ctrl, system, p: dict) -> dict:
    r"""The bound on :math:`V` the proofs give, from the initial conditions and constants only.

    :math:`V(0)` is the law's own :math:`V` (``V_of``: (V1), (V2) or Section III's) at
    :math:`t = 0` with :math:`\ell_\theta` = ``theta_nominal`` and (a law that estimates
    :math:`1/b`) :math:`\ell_b` the value of :math:`b` closest to zero allowed by
    ``b_offset``/``b_amplitude``; :math:`s(0)` comes from the controller's output
    function at the initial state. Nussbaum controllers add
    :func:`nussbaum_budget`. Returns ``V0``, ``V_bound`` and (Nussbaum)
    ``xi_bound``.
    """
    law = law_of(ctrl)
    x0 = np.atleast_1d(np.asarray(p["x0"], float))
    xc0 = law.initial_state(ctrl.params)
    y0 = ctrl.output(0.0, xc0, x0)
    labels = list(ctrl.output_labels)
    half_s2 = float(y0[labels.index("V_s")]) if "V_s" in labels else 0.5 * float(
        y0[labels.index("s")]) ** 2
    kw = _congealed(law, p)
    v0 = float(law.V_of(ctrl.params, half_s2, np.asarray(xc0, float)[:, None], kw["l_theta"],
                        kw.get("l_b"))[0])
    out = {"V0": v0, "V_bound": v0, "xi_bound": math.nan}
    if getattr(law, "nussbaum", None) is not None:
        off, amp = float(p["b_offset"]), abs(float(p["b_amplitude"]))
        g, xb = nussbaum_budget(v0, off - amp, off + amp, float(p["xi0"]), law.nussbaum)
        out["V_bound"], out["xi_bound"] = v0 + g, xb
    return out


def run_one(study: Study, run: int, controller: str) -> tuple[dict, np.ndarray]:
    """One run of one controller: ``(row, trace)``, the table row and :math:`|x|` on the trace grid.

    Failures are returned as a row with ``status = "failed"`` and ``reason``.

    Examples
    --------
    >>> from adaptivebook.apps.studies import default_study, run_one
    >>> row, trace = run_one(default_study(runs=3, tf=1.0), 2, "Theorem1")
    >>> row["status"], trace.shape
    ('ok', (201,))
    """
    return run_many(study, [run], controller)[0]


def _prepare_run(study: Study, run: int) -> tuple:
    """What the controllers of one run share: ``(p, built signals)`` (:func:`_built_signals`).

    The run's numbers are drawn and its signals built once, not once per controller;
    each controller still gets its own copy of ``p`` and its own checks.
    """
    p = study.params(run)
    return p, _built_signals(p)


def run_many(study: Study, runs: Sequence[int], controller: str, prepared=None) -> list:
    """Runs of one controller, integrated as one batch: ``[(row, trace)]`` as :func:`run_one`.

    Each run's loop is built and checked on its own; the runs the native back end
    takes go through one compiled call
    (:func:`~adaptivebook.sim.simulator.simulate_batch`), with the same numbers
    as run by run. ``prepared`` maps a run to its :func:`_prepare_run` (shared by the
    controllers of a chunk); a controller whose constants do not vary between runs is
    built once (:func:`_shared_controller`).
    """
    from ..evaluation import analysis
    from ..sim.simulator import closed_loop, simulate_batch

    tgrid = np.linspace(0.0, study.tf, study.trace_points)
    desc = study.example["system"]
    todo = []  # (row, trace, p, bound, caught warnings, start time) of each run
    jobs, where = [], []
    for run in runs:
        t0 = time.perf_counter()
        shared = prepared.get(run) if prepared else None
        p, (theta, b, sig_caught) = shared if shared is not None else _prepare_run(study, run)
        p = dict(p)  # the run's own (a factory of your own may write into it)
        row = {"run": run, "seed": study.seed, "controller": controller, "status": "ok",
               "reason": ""}
        entry = [row, np.full(tgrid.size, np.nan), p, None, [], t0]
        todo.append(entry)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                system = desc.build()
                theta, b = _checked_signals(theta, b, p, controller)
                ctrl, ctrl_caught = _shared_controller(controller, desc, system, p)
                entry[3] = lyapunov_bound(controller, ctrl, system, p)
                plant = system.plant(theta=theta, b=b, name="plant")
                # the assumptions are checked analytically in _signals (closed_loop samples b
                # and theta on 4001 points in Python: as long as a short simulation)
                loop = closed_loop(plant, ctrl, name=controller, check_assumptions=False)
            entry[4] = sig_caught + ctrl_caught + list(caught)
            jobs.append(dict(loop=loop, tf=study.tf, x0=p["x0"], **study.sim))
            where.append(entry)
        except _run_errors() as err:
            row.update(status="failed", reason=_reason(err))
        except Exception as err:
            _note(err, run, controller)
            raise
        row["wall_s"] = time.perf_counter() - t0
    for entry, (res, sim_caught) in zip(where, simulate_batch(jobs, record=True)):
        row, _, p, bound, caught, t0 = entry
        t1 = time.perf_counter()
        try:
            with warnings.catch_warnings(record=True) as more:
                warnings.simplefilter("always")
                if isinstance(res, Exception):
                    raise res
                xn = analysis.state_norm(res)
                row.update(_merits(res, controller, bound, p, analysis, xn))
                entry[1] = np.interp(tgrid, res.time, xn)
            caught = caught + sim_caught + list(more)
            if caught:
                row["reason"] = "warning: " + "; ".join(sorted({str(w.message)
                                                                 for w in caught}))
        except _run_errors() as err:
            row.update(status="failed", reason=_reason(err))
        except Exception as err:
            _note(err, row["run"], controller)
            raise
        # this run's share: its build, its simulation (its part of a batch) and its merits
        row["wall_s"] += (time.perf_counter() - t1) + getattr(res, "wall_time", 0.0)
    return [(e[0], e[1]) for e in todo]


def _note(err, run, controller):
    """A programming error is not a failed run: say which run raised it, and re-raise."""
    if hasattr(err, "add_note"):  # Python >= 3.11
        err.add_note(f"(raised in run {run}, controller {controller!r} of the study; "
                     f"not recorded as a failed run: a {type(err).__name__} is a "
                     "programming error in the library or the caller's code, not a failure "
                     f"of the run. Reproduce: studies.run_one(study, {run}, "
                     f"{controller!r}))")


def _dissipation_margin(res, controller, p, analysis) -> float:
    """:func:`~adaptivebook.evaluation.analysis.dissipation`'s relative margin, with the
    run's congealed constants known from its sampled numbers (no sampling of b(t))."""
    law = law_of(res.loop.controller)
    kw = _congealed(law, p)
    # the certificate's own, when its constants are these (Theorem 2, the baseline: no l_b,
    # and l_theta the nominal theta the plant carries): the same computation, done once
    kept = law.certified_dissipation(res)
    nominal = getattr((plant_signals(res.loop.plant) or {}).get("theta"), "nominal", None)
    if (kept is not None and "l_b" not in kw and nominal is not None
            and np.array_equal(np.atleast_1d(np.asarray(nominal, float)), kw["l_theta"])):
        return float(kept["relative_margin"])
    return float(law.dissipation(res, **kw)["relative_margin"])


def _merits(res, controller, bound, p, analysis, xn=None) -> dict:
    """The row's figures of merit; ``xn`` is :func:`~adaptivebook.evaluation.analysis.state_norm`
    of ``res`` when the caller has it (the norms are computed once per run)."""
    t = np.asarray(res.time, float)
    xn = analysis.state_norm(res) if xn is None else xn
    tf = float(t[-1])
    out = {f"x_norm_{w:g}": float(np.interp(w, t, xn)) if w <= tf + 1e-12 else math.nan
           for w in NORM_TIMES}
    out["max_abs_u"] = float(np.max(np.abs(analysis.signal(res, "u"))))
    exact = None  # |x| without underflow, read by decay_rate and envelope: computed once
    try:
        exact = analysis.exact_norm(res)
        out["decay_rate"] = analysis.decay_rate(res, norm=exact)
    except ValueError:
        out["decay_rate"] = math.nan
    out["dissipation_margin"] = _dissipation_margin(res, controller, p, analysis)
    nuss = "xi" in law_of(res.loop.controller).states
    xi = analysis.signal(res, "xi") if nuss else None
    out["xi_min"] = float(xi.min()) if nuss else math.nan
    out["xi_max"] = float(xi.max()) if nuss else math.nan
    try:
        out["envelope"] = float(analysis.envelope(res, norm=exact))
    except InputError:  # a law that claims no exponential rate
        out["envelope"] = math.nan
    labels = list(res.output_labels)
    if "V_s" in labels:
        s_max = math.sqrt(2 * float(np.max(analysis.signal(res, "V_s"))))
    else:
        s_max = float(np.max(np.abs(analysis.signal(res, "s"))))
    out["V_bound"] = bound["V_bound"]
    out["xi_bound"] = bound["xi_bound"]
    out["s_ratio"] = s_max / math.sqrt(2 * bound["V_bound"]) if bound["V_bound"] > 0 else (
        0.0 if s_max == 0 else math.inf)
    out["nfev"] = int(res.nfev)
    return out


#: one run at a time per process: the design engine's evaluation functions share their
#: input/output buffers, so threads of one process (Dask with processes=False) must not
#: interleave runs. Uncontended (and free) with one thread per process.
_RUN_LOCK = threading.Lock()


def _run_chunk(study: Study, runs: Sequence[int]) -> list:
    """The worker's job: rebuild and simulate the given runs (every controller).

    Each controller's runs are integrated as one batch (:func:`run_many`); the
    rows come run by run, controller by controller, whatever the chunk.
    """
    runs = [int(i) for i in runs]
    with _RUN_LOCK:
        prepared = {run: _prepare_run(study, run) for run in runs}
        by = {c: run_many(study, runs, c, prepared) for c in study.controllers}
    return [by[c][k] for k in range(len(runs)) for c in study.controllers]


# ----------------------------------------------------------------------------- executors
def _chunks(runs: int, size: int) -> list[list[int]]:
    return [list(range(a, min(a + size, runs))) for a in range(0, runs, size)]


def _mp_context():
    # fork: the workers inherit the imported library (spawn re-imports it, ~4 s each)
    if sys.platform == "linux" and "fork" in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context()


def _worker_init(parent: int) -> None:
    """A worker ends with its parent, whatever signal the parent gets.

    Linux ``PR_SET_PDEATHSIG``: the kernel sends SIGTERM to the worker when its
    parent dies (even by SIGKILL). Ctrl-C is the parent's to handle: it ends the
    workers itself.
    """
    import ctypes
    import ctypes.util
    import signal

    try:
        ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True).prctl(1, signal.SIGTERM)
    except (OSError, AttributeError, TypeError):  # pragma: no cover - not Linux
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler (it forked us)


def _end_pool(pool) -> None:
    """Stop a process pool now: queued chunks cancelled, running workers terminated."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(5)


@contextlib.contextmanager
def term_as_interrupt():
    """In the main thread, SIGTERM raises SystemExit(143) so that cleanup runs."""
    import signal

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_study(study: Study, executor: str = "process", workers: int | None = None,
              scheduler: str | None = None, chunksize: int | None = None,
              progress: bool = False, processes: bool = True, client=None) -> StudyResult:
    """Run every run of ``study`` and collect the table.

    Parameters
    ----------
    study : Study
    executor : {"serial", "process", "dask"}
        ``"process"`` (default) uses a ``ProcessPoolExecutor``; ``"dask"`` a
        ``dask.distributed`` client: ``client`` if given, else one connected to
        ``scheduler`` (an address such as ``"tcp://10.0.0.5:8786"``), else a
        ``LocalCluster`` of ``workers`` workers (processes, or threads with
        ``processes=False``: correct, but the runs of one process take turns, so
        threads give no speedup) started and closed here.
    workers : int, optional
        Worker processes (default: the number of CPUs).
    chunksize : int, optional
        Runs per task (default: about 4 tasks per worker, at most 25 runs).
    progress : bool
        A tqdm progress bar on stderr (runs done, failures, time left).

    Returns
    -------
    StudyResult
        The same table for every executor and worker count.

    Examples
    --------
    >>> from adaptivebook.apps.studies import Grid, Study, run_study
    >>> st = Study("section3a", runs=3, tf=2.0, vary={"lam": Grid([0.5, 1.0, 2.0])})
    >>> run_study(st, executor="serial").table["lam"].tolist()
    [0.5, 1.0, 2.0]
    """
    if executor not in ("serial", "process", "dask"):
        raise ValueError(f"executor={executor!r}: choose 'serial', 'process' or 'dask'")
    _require_extra("run_study", ("pandas",) + (("tqdm",) if progress else ()))
    from ..core.validation import check_int

    workers = (os.cpu_count() or 1) if workers is None else check_int(workers, "workers", 1)
    if chunksize is None:
        chunksize = max(1, min(25, math.ceil(study.runs / (4 * workers))))
    chunksize = check_int(chunksize, "chunksize", 1,
                          why="runs per task; chunksize <= 0 would run nothing")
    chunks = _chunks(study.runs, int(chunksize))  # a chunk's runs: one batch per controller
    workers = min(workers, len(chunks))  # no idle worker: 40 workers for 2 runs start 2
    wall0 = time.perf_counter()
    bar = _progress(study.runs, progress, f"{study.label} ({executor})")
    results: dict[int, list] = {}

    def collect(idx, chunk_result):
        results[idx] = chunk_result
        bar.update(len(chunks[idx]), sum(r["status"] != "ok" for r, _ in chunk_result))

    try:
        if executor == "serial":
            for idx, ch in enumerate(chunks):
                collect(idx, _run_chunk(study, ch))
        elif executor == "process":
            from concurrent.futures import ProcessPoolExecutor, as_completed

            pool = ProcessPoolExecutor(max_workers=workers,
                                       mp_context=_mp_context(), initializer=_worker_init,
                                       initargs=(os.getpid(),))
            try:  # the workers end with this process (Ctrl-C, SIGTERM, or its death)
                with term_as_interrupt():
                    futs = {pool.submit(_run_chunk, study, ch): idx
                            for idx, ch in enumerate(chunks)}
                    for f in as_completed(futs):
                        collect(futs[f], f.result())
            except BaseException:
                _end_pool(pool)
                raise
            pool.shutdown(wait=True)
        else:
            with _dask_client(client, scheduler, workers, processes) as cl:
                from dask.distributed import as_completed

                futs = cl.map(_run_chunk, [study] * len(chunks), chunks, pure=False)
                where = {f.key: i for i, f in enumerate(futs)}
                for f in as_completed(futs):
                    collect(where[f.key], f.result())
    finally:
        bar.close()
    pairs = [pr for idx in sorted(results) for pr in results[idx]]
    return StudyResult.from_rows(study, pairs, wall_time=time.perf_counter() - wall0,
                                 executor=executor, workers=1 if executor == "serial" else workers)


@contextlib.contextmanager
def _dask_client(client, scheduler, workers, processes):
    if client is not None:
        yield client
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as err:  # pragma: no cover - depends on the installation
        raise ImportError("executor='dask' needs dask.distributed: "
                          'pip install "adaptivebook[dask]"') from err
    if scheduler:
        with Client(scheduler) as cl:
            yield cl
        return
    import logging

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=processes,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as cl:
        yield cl


class _Bar:
    def __init__(self, total, enabled, desc):
        self.bar, self.failed = None, 0
        if enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="run", file=sys.stderr,
                            smoothing=0.1, dynamic_ncols=True)
            self.bar.set_postfix(failed=0)

    def update(self, n, failed):
        self.failed += failed
        if self.bar is not None:
            self.bar.update(n)
            self.bar.set_postfix(failed=self.failed)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _progress(total, enabled, desc):
    return _Bar(total, enabled, desc)


# ----------------------------------------------------------------------------- results
class StudyResult:
    """A study's results: ``table`` (tidy DataFrame), ``traces`` and ``time`` (for the band).

    ``traces[i]`` is :math:`|x(t)|` of ``table`` row ``i`` on ``time`` (NaN for a
    failed run). ``wall_time``, ``executor`` and ``workers`` say how it ran.
    """

    #: columns of the table (then one per varied quantity, vectors split into _1, _2 ...)
    COLUMNS = ["run", "seed", "controller", "status", "x_norm_1", "x_norm_2", "x_norm_5",
               "x_norm_10", "max_abs_u", "decay_rate", "dissipation_margin", "xi_min",
               "xi_max", "envelope", "V_bound", "xi_bound", "s_ratio", "nfev", "reason"]

    def __init__(self, study, table, traces, time_grid, wall_time=math.nan, executor="",
                 workers=1, run_times=None):
        self.study, self.table, self.traces, self.time = study, table, traces, time_grid
        self.wall_time, self.executor, self.workers = wall_time, executor, workers
        self.run_times = run_times

    @classmethod
    def from_rows(cls, study, pairs, **kw):
        """The result of a study from its runs' rows and traces."""
        _require_extra("a study's result table", ("pandas",))
        import pandas as pd

        rows, traces, wall, draws = [], [], [], {}
        for row, tr in pairs:
            row = dict(row)
            wall.append(row.pop("wall_s", math.nan))
            if row["run"] not in draws:  # one draw per run, not per controller
                draws[row["run"]] = study.draw(row["run"])
            p = draws[row["run"]]
            for name, v in p.items():
                if isinstance(v, tuple):
                    for j, vj in enumerate(v, start=1):
                        row[f"{name}_{j}"] = vj
                else:
                    row[name] = v
            rows.append(row)
            traces.append(tr)
        table = pd.DataFrame(rows)
        for c in cls.COLUMNS:
            if c not in table:
                table[c] = math.nan if c != "reason" else ""
        extra = [c for c in table.columns if c not in cls.COLUMNS]
        table = table[cls.COLUMNS + extra]
        table["nfev"] = table["nfev"].astype("Int64")
        table["run"] = table["run"].astype("int64")
        tgrid = np.linspace(0.0, study.tf, study.trace_points)
        return cls(study, table, np.array(traces).reshape(len(traces), tgrid.size), tgrid,
                   run_times=np.array(wall), **kw)

    @property
    def failed(self):
        return self.table[self.table["status"] != "ok"]

    def save(self, out, csv: bool = False, figures: bool = True) -> list[Path]:
        """Write ``runs.parquet`` (``runs.csv``), ``traces.parquet``, figures, ``summary.txt``.

        The folder appears whole or not at all: everything is written into a
        temporary folder next to ``out``, which then replaces it in one atomic
        swap, under a lock (a concurrent save into ``out`` is refused). An
        ``out`` that exists and is not a previous output (``''``, ``.``, a file,
        a folder of one's own files) is refused before anything is written
        (:func:`adaptivebook.core.outdir.check_target`).
        """
        from ..core.outdir import Lock, check_target

        out = check_target(out, "out", known=STUDY_FILES)
        with Lock(out, "adaptivebook study"):
            return self._save_locked(out, csv, figures)

    def _save_locked(self, out, csv: bool = False, figures: bool = True) -> list[Path]:
        """:meth:`save` for a caller that holds the lock and checked ``out``."""
        with atomic_dir(out) as tmp:
            written = self._write(tmp, csv, figures)
        return [Path(out) / p.name for p in written]

    def _write(self, tmp: Path, csv: bool, figures: bool) -> list[Path]:
        _require_extra("StudyResult.save (Parquet files)")
        import pandas as pd

        files = [tmp / "runs.parquet"]
        self.table.to_parquet(files[0], index=False)
        if csv:
            files.append(tmp / "runs.csv")
            self.table.to_csv(files[-1], index=False)
        tr = pd.DataFrame(self.traces, columns=[f"{t:.6g}" for t in self.time])
        tr.insert(0, "controller", self.table["controller"].to_numpy())
        tr.insert(0, "run", self.table["run"].to_numpy())
        files.append(tmp / "traces.parquet")
        tr.to_parquet(files[-1], index=False)
        ok = bool(len(self.table)) and bool((self.table["status"] == "ok").any())
        if figures and ok:  # no figure of nothing: the failure reasons are in summary.txt
            files += save_figures(self, tmp)
        files.append(tmp / "summary.txt")
        files[-1].write_text(self.summary_text() + ("" if ok or not figures else
                             "\n(no figures: no run succeeded)") + "\n")
        return files

    def summary_text(self) -> str:
        """A short plain-text summary per controller."""
        t = self.table
        st = self.study
        lines = [f"{st!r}", f"{len(t)} rows ({st.runs} runs x {len(st.controllers)} controllers), "
                 f"{int((t.status != 'ok').sum())} failed", ""]
        head = (f"{'controller':10s} {'ok':>5s} {'fail':>5s} {'|x(tf)| med':>11s} "
                f"{'rate min':>8s} {'rate med':>8s} {'max|u| med':>10s} {'max|u| max':>10s} "
                f"{'margin max':>10s} {'s_ratio max':>11s}")
        lines.append(head)
        last = [c for c in ("x_norm_10", "x_norm_5", "x_norm_2", "x_norm_1")
                if t[c].notna().any()]
        for c in st.controllers:
            g = t[t.controller == c]
            ok = g[g.status == "ok"]

            def f(v, fmt):
                return format(v, fmt) if np.isfinite(v) else "-"

            lines.append(
                f"{c:10s} {len(ok):5d} {len(g) - len(ok):5d} "
                f"{f(ok[last[0]].median() if last and len(ok) else np.nan, '11.3e')} "
                f"{f(ok.decay_rate.min() if len(ok) else np.nan, '8.3f')} "
                f"{f(ok.decay_rate.median() if len(ok) else np.nan, '8.3f')} "
                f"{f(ok.max_abs_u.median() if len(ok) else np.nan, '10.4g')} "
                f"{f(ok.max_abs_u.max() if len(ok) else np.nan, '10.4g')} "
                f"{f(ok.dissipation_margin.max() if len(ok) else np.nan, '10.1e')} "
                f"{f(ok.s_ratio.max() if len(ok) else np.nan, '11.3g')}")
        if last:
            lines.append(f"(|x(tf)|: {last[0]}; s_ratio = max|s| / sqrt(2 V_bound) <= 1 is the "
                         "proofs' bound)")
        reasons = self.failed["reason"].value_counts()
        if len(reasons):
            lines += ["", "failures:"] + [f"  {n} x {r[:160]}" for r, n in reasons.items()]
        return "\n".join(lines)


def load(folder) -> StudyResult:
    """Read the table and traces written by :meth:`StudyResult.save` (no study object).

    Examples
    --------
    >>> from adaptivebook.apps.studies import Study, load, run_study
    >>> import tempfile
    >>> res = run_study(Study("section3a", runs=2, tf=1.0), executor="serial")
    >>> d = tempfile.mkdtemp()
    >>> _ = res.save(d + "/out", figures=False)
    >>> load(d + "/out").table.equals(res.table)
    True
    """
    _require_extra("studies.load (Parquet files)")
    import pandas as pd

    folder = Path(folder)
    table = pd.read_parquet(folder / "runs.parquet")
    tr = pd.read_parquet(folder / "traces.parquet")
    cols = [c for c in tr.columns if c not in ("run", "controller")]
    return StudyResult(None, table, tr[cols].to_numpy(), np.array([float(c) for c in cols]))


def _check_sim(sim) -> dict:
    """``Study.sim``: keyword arguments of ``simulate``, checked as ``simulate`` checks them."""
    import inspect

    from ..core.validation import check_solver_options
    from ..sim.simulator import simulate

    if not isinstance(sim, dict):
        raise TypeError(f"sim must be a dict of simulate() options, got {type(sim).__name__}")
    sig = inspect.signature(simulate).parameters
    allowed = [k for k in sig if k not in ("loop", "tf", "x0", "params")]
    bad = [k for k in sim if k not in allowed]
    if bad:
        raise ValueError(f"sim: unknown simulate() options {bad}; known: {allowed}")
    solver = ("method", "rtol", "atol", "n_points", "dense_per_step", "max_rhs_per_segment",
              "fallback", "max_step")
    opts = {k: sim.get(k, sig[k].default) for k in solver}
    check_solver_options(**opts, **{k: sim[k] for k in ("progress", "fast", "quadratures")
                                    if k in sim})
    return dict(sim)


#: Files a previous study output holds (for folders written before the marker).
STUDY_FILES = ("runs.parquet", "runs.csv", "traces.parquet", "summary.txt", "band.png",
               "band.svg", "rate_effort.png", "rate_effort.svg")


@contextlib.contextmanager
def atomic_dir(out):
    """Yield a temporary folder next to ``out``; on success it replaces ``out`` whole.

    The caller holds :class:`adaptivebook.core.outdir.Lock` on ``out``. Hidden
    folders of a run killed hard are recovered or removed first; the swap is
    :func:`adaptivebook.core.outdir.swap_into_place`.
    """
    from ..core.outdir import make_temp, mark, recover, swap_into_place

    out = Path(out)
    out.resolve().parent.mkdir(parents=True, exist_ok=True)
    recover(out)
    tmp = make_temp(out)  # 0777 & ~umask, as reproduce's (mkdtemp alone: 0700)
    try:
        yield tmp
        mark(tmp, "study")
        swap_into_place(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


# ----------------------------------------------------------------------------- plots
_COLORS = {"AC": "tab:green", "Theorem1": "tab:blue", "Theorem2": "tab:red",
           "III-A": "tab:blue", "III-B": "tab:purple", "III-C": "tab:red"}


def _lam_of(result, c, ok):
    if _registry.get(c).fixed_lam is not None:  # the baseline: lambda = 0 by design
        return _registry.get(c).fixed_lam
    if "lam" in ok:
        return float(ok["lam"].min())
    return float(result.study.base()["lam"]) if result.study is not None else math.nan


def plot_band(result: StudyResult, axes=None):
    r""":math:`|x(t)|` over the runs, one panel per controller: median, 5-95 % and min-max, log y.

    The dashed line is :math:`N_\max e^{-\lambda t}`, the guarantee's rate through the
    largest measured :math:`N = \sup_t |x(t)| e^{\lambda t}` of the runs (:math:`\lambda`:
    the smallest of the runs), so every run lies below it; the baseline
    (:math:`\lambda = 0`) has no rate to draw. Failed runs are counted in each panel's title.
    """
    import matplotlib.pyplot as plt

    tab = result.table
    names = list(tab["controller"].unique())
    if axes is None:
        _, axes = plt.subplots(1, len(names), figsize=(3.6 * len(names), 3.4), sharey=True,
                               squeeze=False)
        axes = axes[0]
    t = result.time
    for ax, c in zip(axes, names):
        sel = (tab["controller"] == c).to_numpy()
        ok = sel & (tab["status"] == "ok").to_numpy()
        nfail = int(sel.sum() - ok.sum())
        col = _COLORS.get(c, "tab:gray")
        if ok.any():
            q = np.nanpercentile(result.traces[ok], [0, 5, 50, 95, 100], axis=0)
            ax.fill_between(t, q[0], q[4], color=col, alpha=0.15, lw=0, label="min-max")
            ax.fill_between(t, q[1], q[3], color=col, alpha=0.35, lw=0, label="5-95 %")
            ax.plot(t, q[2], color=col, lw=1.2, label="median")
            lam = _lam_of(result, c, tab[ok])
            if lam > 0:
                N = float(tab.loc[ok, "envelope"].max())
                ax.plot(t, N * np.exp(-lam * t), color="k", ls="--", lw=0.9,
                        label=rf"$N_{{\max}}\,e^{{-{lam:g}t}}$")
        ax.set_yscale("log")
        title = f"{c}: {int(ok.sum())} runs"
        if nfail:
            title += f", {nfail} FAILED"
        ax.set(xlabel="t (s)", title=title)
        ax.legend(fontsize=7, loc="lower left")
    axes[0].set_ylabel("|x(t)|")
    return axes


def plot_rate_effort(result: StudyResult, axes=None):
    r"""Fitted decay rate against :math:`\max |u|` (log), a colour per controller; failures counted.

    The right panel counts the failed runs per controller (their reasons are
    in ``table.reason`` and the text summary).
    """
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(9, 3.6), gridspec_kw={"width_ratios": [3, 1]})
    ax, axf = axes
    tab = result.table
    names = list(tab["controller"].unique())
    for c in names:
        g = tab[(tab["controller"] == c) & (tab["status"] == "ok")]
        ax.scatter(g["max_abs_u"], g["decay_rate"], s=9, alpha=0.6, color=_COLORS.get(c),
                   label=c)
        lam = _lam_of(result, c, g) if len(g) else 0.0
        if lam > 0:
            ax.axhline(lam, color=_COLORS.get(c), ls=":", lw=0.8)
    ax.set_xscale("log")
    ax.set(xlabel="max |u|", ylabel="fitted decay rate (1/s)",
           title="rate against effort (dotted: lambda)")
    ax.legend(fontsize=7)
    fails = [int(((tab["controller"] == c) & (tab["status"] != "ok")).sum()) for c in names]
    axf.bar(range(len(names)), fails, color=[_COLORS.get(c, "gray") for c in names])
    for i, n in enumerate(fails):
        axf.text(i, n, str(n), ha="center", va="bottom", fontsize=8)
    axf.set_xticks(range(len(names)), names, rotation=30, fontsize=7)
    axf.set(title="failed runs", ylim=(0, max(1, max(fails)) * 1.25))
    return axes


def save_figures(result: StudyResult, folder) -> list[Path]:
    """``band`` and ``rate_effort`` as PNG and SVG, byte-for-byte reproducible."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    folder = Path(folder)
    out = []
    with matplotlib.rc_context({"svg.hashsalt": "adaptivebook", "svg.fonttype": "path"}):
        figs = {}
        ncol = result.table["controller"].nunique()
        fig, axes = plt.subplots(1, ncol, figsize=(3.6 * ncol, 3.4), sharey=True, squeeze=False)
        plot_band(result, axes[0])
        figs["band"] = fig
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), gridspec_kw={"width_ratios": [3, 1]})
        plot_rate_effort(result, axes)
        figs["rate_effort"] = fig
        for stem, fig in figs.items():
            fig.tight_layout()
            fig.savefig(folder / f"{stem}.png", dpi=110, metadata={"Software": None})
            fig.savefig(folder / f"{stem}.svg", metadata={"Date": None})
            plt.close(fig)
            out += [folder / f"{stem}.png", folder / f"{stem}.svg"]
    return out


# ----------------------------------------------------------------------------- CLI
def add_parser(subparsers):
    """Register ``adaptivebook study`` on an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "study", help="Monte Carlo study of Section V (all three controllers)",
        description="Run the default study: Section V, all three controllers, theta(t) "
                    "switching amplitude (radius <= delta), frequency and phase, b(t) offset "
                    "and amplitude within Assumption 2, x0 in [-1.5, 1.5] x [-3, 3]. Writes "
                    "runs.parquet, traces.parquet, band/rate_effort figures (PNG, SVG) and "
                    "summary.txt.")
    p.add_argument("--runs", type=int, default=200, help="number of runs (default 200)")
    p.add_argument("--workers", type=int, default=None, help="workers (default: CPU count)")
    p.add_argument("--executor", choices=("serial", "process", "dask"), default="process")
    p.add_argument("--scheduler", default=None,
                   help="address of a running Dask scheduler (implies --executor dask)")
    p.add_argument("--seed", type=int, default=0, help="seed of the study (default 0)")
    p.add_argument("--tf", type=float, default=10.0, help="horizon in s (default 10)")
    p.add_argument("--out", default="study", help="output directory (default: study)")
    p.add_argument("--csv", action="store_true", help="also write runs.csv")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.add_argument("--family", default=None, metavar="FILE.py:FUNCTION",
                   help="your own sampled family: a function of the run's numpy Generator "
                        "returning the run's theta, b, x0 and constants (a module:function "
                        "or a file.py:function; see adaptivebook.apps.studies.Family)")
    p.set_defaults(func=run)
    return p


def load_family(spec: str) -> Family:
    """``"file.py:function"`` or ``"package.module:function"`` as a :class:`Family`.

    A file is imported as a module of its own name (kept in ``sys.modules``, so that
    worker processes find the function again).

    Examples
    --------
    >>> from adaptivebook.apps.studies import load_family
    >>> load_family("adaptivebook.apps.studies:family_rng").by
    'rng'
    >>> load_family("nothing")
    Traceback (most recent call last):
    ...
    ValueError: --family='nothing' must be FILE.py:FUNCTION or MODULE:FUNCTION
    """
    import importlib
    import importlib.util

    where, sep, name = str(spec).rpartition(":")
    if not sep or not where or not name.isidentifier():
        raise ValueError(f"--family={spec!r} must be FILE.py:FUNCTION or MODULE:FUNCTION")
    if where.endswith(".py"):
        path = Path(where).resolve()
        if not path.is_file():
            raise ValueError(f"--family={spec!r}: no file {path}")
        mod_name = path.stem if path.stem.isidentifier() else "adaptivebook_family"
        module = sys.modules.get(mod_name)
        if module is None or Path(getattr(module, "__file__", "") or "").resolve() != path:
            loc = importlib.util.spec_from_file_location(mod_name, path)
            module = importlib.util.module_from_spec(loc)
            sys.modules[mod_name] = module
            loc.loader.exec_module(module)
    else:
        module = importlib.import_module(where)
    func = getattr(module, name, None)
    if not callable(func):
        raise ValueError(f"--family={spec!r}: {where} has no function {name!r}")
    return Family(func)


def run(args) -> int:
    """``adaptivebook study``: run :func:`default_study` and write its files atomically."""
    import matplotlib

    matplotlib.use("Agg")
    from ..core.outdir import Lock, OutputError, check_target, completed_since

    executor = "dask" if args.scheduler else args.executor
    own = None
    if getattr(args, "family", None):  # your own theta, b, x0 ...: refused before any work
        import dataclasses

        try:
            own = dataclasses.replace(default_study(runs=args.runs, seed=args.seed, tf=args.tf),
                                      family=load_family(args.family))
        except (ValueError, TypeError, ImportError, OSError) as err:
            print(f"error: --family: {err}", file=sys.stderr)
            return 2
    try:  # the target is checked and locked before any work
        out = check_target(args.out, "--out", known=STUDY_FILES)
        lock = Lock(out, "adaptivebook study").__enter__()
    except OutputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    started = time.time()
    try:  # SIGTERM, like Ctrl-C, unwinds: workers ended, temporary folder removed
        with term_as_interrupt():
            study = own or default_study(runs=args.runs, seed=args.seed, tf=args.tf)
            res = run_study(study, executor=executor, workers=args.workers,
                            scheduler=args.scheduler, progress=not args.quiet)
            files = res._save_locked(out, csv=args.csv)
    except (KeyboardInterrupt, SystemExit) as err:
        code = err.code if isinstance(err, SystemExit) else 130
        if completed_since(out, started):  # the signal came after the new folder was in place
            print(f"\ninterrupted after the output was complete: {args.out}/ is written in "
                  "full", file=sys.stderr)
            return 0
        print(f"\ninterrupted: nothing written ({args.out} is as it was)", file=sys.stderr)
        return code if isinstance(code, int) else 1
    finally:
        lock.__exit__(None, None, None)
    if not args.quiet:
        print(res.summary_text())
        print(f"\n{study.runs} runs x {len(study.controllers)} controllers in "
              f"{res.wall_time:.1f} s ({executor}, {res.workers} worker(s)); wrote "
              f"{', '.join(f.name for f in files)} to {args.out}/")
    return 0


def main(argv=None) -> int:  # pragma: no cover - python -m adaptivebook.apps.studies
    parser = argparse.ArgumentParser(prog="adaptivebook")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
