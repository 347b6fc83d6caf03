r"""Every shipped law by its label: one registry for studies, figures, the CLI, docs and tests.

A :class:`LawEntry` names a law's factory and says how to build it from a study's
sampled constants (``study``) and as a small demonstration loop (``example``). Code
that used to compare paper labels asks the entry (``known_direction``,
``nussbaum``, ...) or the law it builds. :func:`register` adds a law of your own:
it then enters studies and the law battery of the test suite like the paper's.

=====================  ===========================================  ==================
label                  law                                          family
=====================  ===========================================  ==================
``AC``                 Theorem 1 with :math:`\lambda = 0` (Chen & Astolfi)  regulation
``Theorem1``           Theorem 1                                    regulation
``Theorem2``           Theorem 2                                    regulation
``III-A`` ... ``III-C``  the scalar laws of Section III               regulation
``exact`` ...          the tracking designs of ``laws.tracking``    tracking
``MRAC``               model-reference adaptive control             mrac
=====================  ===========================================  ==================

Examples
--------
>>> from adaptivebook.laws.registry import LAWS, get
>>> sorted(LAWS)[:3], get("Theorem2").nussbaum, get("Theorem1").known_direction
(['AC', 'III-A', 'III-B'], True, True)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..core.validation import InputError

__all__ = ["LawEntry", "LAWS", "register", "get"]


@dataclass(frozen=True)
class LawEntry:
    r"""One law: its label, title, family, and how to build it.

    Attributes
    ----------
    label, title, family : str
        The registry key, the name in messages and figures, and the loop it closes
        (``"regulation"``, ``"tracking"``, ``"mrac"``).
    example : callable
        Called with no argument, it returns the parts of a small loop of this law as a
        dict (``plant``, ``controller``, optionally ``reference`` and ``command``, then
        ``x0`` and ``tf``), with the settings of its notebook
        (``adaptivebook.sim.simulator.example_loop`` closes it).
    study : callable or None
        Called with a system and a study's sampled constants ``p``, it returns the
        controller (``None``: studies cannot build this law).
    known_direction, nussbaum, needs_lam, b_is_one : bool
        What the law assumes of the plant and its constants (Assumption 2: the sign of
        :math:`b`; a Nussbaum gain instead; :math:`\lambda > 0`; :math:`b = 1`). The law
        battery checks them against the law the entry builds.
    fixed_lam : float or None
        The rate the law fixes by design (the baseline: 0).
    study_reads : tuple of str or None
        Every key of ``p`` that ``study`` reads (besides the system). A study builds the
        controller once for runs whose values of these keys are equal and reuses it
        (a controller is immutable in use); ``None``, the default for a law of your
        own: built afresh in every run.
    """

    label: str
    """The registry key."""
    title: str
    """The name in messages and figures."""
    family: str
    """The loop it closes: ``"regulation"``, ``"tracking"`` or ``"mrac"``."""
    example: Callable
    """Builds the parts of a small loop of this law (the class docstring)."""
    study: Callable | None = None
    """Builds the controller for a study's system and constants (``None``: not in studies)."""
    known_direction: bool = False
    """The law assumes the sign of b known (Assumption 2)."""
    nussbaum: bool = False
    """The law uses a Nussbaum gain instead of a known sign of b."""
    needs_lam: bool = False
    """The law needs a rate lambda > 0."""
    b_is_one: bool = False
    """The law assumes b = 1."""
    fixed_lam: float | None = None
    """The rate the law fixes by design (the baseline: lambda = 0), else None."""
    study_reads: tuple | None = None
    """Every key of ``p`` that ``study`` reads (``None``: unknown, no reuse across runs)."""
    about: str = field(default="", compare=False)
    """Free text about the law (left out of comparisons)."""


LAWS: dict = {}
"""Label -> entry, in the order of the paper."""


def register(entry: LawEntry, replace: bool = False) -> LawEntry:
    """Add ``entry`` under its label (``replace=True`` to overwrite one).

    Examples
    --------
    >>> from adaptivebook.laws.registry import LAWS, LawEntry, register
    >>> e = register(LawEntry("demo", "a demo", "regulation", example=dict))
    >>> "demo" in LAWS
    True
    >>> _ = LAWS.pop("demo")
    """
    if not isinstance(entry, LawEntry):
        raise InputError(f"entry must be a LawEntry, got {type(entry).__name__}")
    if entry.label in LAWS and not replace:
        raise InputError(f"a law is registered as {entry.label!r} already "
                         "(register(..., replace=True) to replace it)")
    LAWS[entry.label] = entry
    return entry


def get(label: str) -> LawEntry:
    """The entry of ``label``; a clear error naming the registered labels otherwise."""
    try:
        return LAWS[label]
    except (KeyError, TypeError):
        raise InputError(f"unknown law {label!r}: the registered laws are "
                         f"{', '.join(LAWS)}") from None


# ----------------------------------------------------------------------------- the paper's
def _gains(system, p) -> list:
    return np.broadcast_to(np.asarray(p.get("k", 1.0), float), (system.n,)).tolist()


def _reg_example(factory_name, **kw):
    """A Section V loop (wing rock, the paper's constants) of one regulation law."""
    def example():
        from ..model.signals import Switching, wingrock_b
        from ..model.systems import wingrock_system
        from . import regulation as R

        wing = wingrock_system()
        theta = Switching([-26.6667, 0.67485], relative=0.02, omega=3.0)
        plant = wing.plant(theta=theta, b=wingrock_b(), name="plant")
        ctrl = getattr(R, factory_name)(wing, **kw)
        return dict(plant=plant, controller=ctrl, x0=[-1.0, 2.5], tf=2.0)
    return example


def _scalar_example(factory_name, theta_rel, b, **kw):
    def example():
        from ..model.signals import Switching, wingrock_b
        from ..model.systems import scalar_system
        from . import regulation as R

        theta = Switching([1.0], relative=theta_rel, omega=3.0) if theta_rel else 1.0
        bt = wingrock_b(offset=1.0, amplitude=0.2) if b == "varying" else 1.0
        plant = scalar_system().plant(theta=theta, b=bt, name="plant")
        return dict(plant=plant, controller=getattr(R, factory_name)(**kw), x0=[1.0], tf=2.0)
    return example


def _tracking_example(factory_name, reference, **kw):
    def example():
        from ..model.references import SquareWave, reference_model, sine_reference
        from ..model.systems import wingrock_system
        from . import tracking as T

        wing = wingrock_system()
        plant = wing.plant(theta=[-26.6667, 0.67485], b=-2.0, name="plant")
        ctrl = getattr(T, factory_name)(wing, **kw)
        if reference == "model":
            return dict(plant=plant, controller=ctrl, reference=reference_model(2),
                        command=SquareWave(0.2, 10.0), x0=[0.1, 0.0], tf=2.0)
        return dict(plant=plant, controller=ctrl, reference=sine_reference(2, [0.2], [1.0]),
                    x0=[0.1, 0.0], tf=2.0)
    return example


def _mrac_example():
    from ..model.references import SquareWave
    from ..model.systems import wingrock_system
    from . import mrac as M

    wing = wingrock_system()
    return dict(plant=wing.plant(theta=[-26.6667, 0.67485], b=-2.0, name="plant"),
                controller=M.mrac_controller(wing, direction=-1, gamma_w=5.0),
                reference=M.mrac_reference_model(2), command=SquareWave(0.2, 10.0),
                x0=[0.0, 0.0], tf=2.0)


def _study_ac(system, p):
    from .regulation import asymptotic_controller

    return asymptotic_controller(system, delta=p["delta"], k=_gains(system, p),
                                 Gamma=p["Gamma"], rho_hat0=p["rho_hat0"],
                                 eps_psi=p["eps_psi"], gamma_rho=p["gamma_rho"],
                                 theta_hat0=p["theta_hat0"])


def _study_t1(system, p):
    from .regulation import theorem1_controller

    return theorem1_controller(system, lam=p["lam"], delta=p["delta"], k=_gains(system, p),
                               Gamma=p["Gamma"], rho_hat0=p["rho_hat0"], eps_psi=p["eps_psi"],
                               gamma_rho=p["gamma_rho"], theta_hat0=p["theta_hat0"])


def _study_t2(system, p):
    from ..model.nussbaum import sin_exp
    from .regulation import theorem2_controller

    return theorem2_controller(system, lam=p["lam"], delta=p["delta"], k=_gains(system, p),
                               Gamma=p["Gamma"], nussbaum=sin_exp, eps_psi=p["eps_psi"],
                               theta_hat0=p["theta_hat0"], xi0=p["xi0"])


def _scalar_common(system, p):
    return dict(lam=p["lam"], k=_gains(system, p)[0], gamma_a=p["gamma_a"], a_hat0=p["a_hat0"])


def _study_3a(system, p):
    from .regulation import example_a_controller

    return example_a_controller(**_scalar_common(system, p))


def _study_3b(system, p):
    from .regulation import example_b_controller

    return example_b_controller(delta=p["delta"], **_scalar_common(system, p))


def _study_3c(system, p):
    from ..model.nussbaum import sin_exp
    from .regulation import example_c_controller

    return example_c_controller(delta=p["delta"], xi0=p["xi0"], nussbaum=sin_exp,
                                **_scalar_common(system, p))


#: the keys of p each study factory reads (a test checks them against the factories)
_READS_AC = ("delta", "k", "Gamma", "rho_hat0", "eps_psi", "gamma_rho", "theta_hat0")
_READS_T1 = ("lam",) + _READS_AC
_READS_T2 = ("lam", "delta", "k", "Gamma", "eps_psi", "theta_hat0", "xi0")
_READS_3A = ("lam", "k", "gamma_a", "a_hat0")

_G = dict(delta=0.6, k=1, Gamma=1e-3)
for _e in [
    LawEntry("AC", "the asymptotic controller (Theorem 1, lambda = 0)", "regulation",
             _reg_example("asymptotic_controller", rho_hat0=-0.3, **_G), _study_ac,
             known_direction=True, fixed_lam=0.0, study_reads=_READS_AC),
    LawEntry("Theorem1", "Theorem 1", "regulation",
             _reg_example("theorem1_controller", lam=0.6, rho_hat0=-0.3, **_G), _study_t1,
             known_direction=True, needs_lam=True, study_reads=_READS_T1),
    LawEntry("Theorem2", "Theorem 2", "regulation",
             _reg_example("theorem2_controller", lam=0.6, **_G), _study_t2,
             nussbaum=True, needs_lam=True, study_reads=_READS_T2),
    LawEntry("III-A", "the law of Section III-A", "regulation",
             _scalar_example("example_a_controller", 0.0, 1.0, lam=1.0), _study_3a,
             b_is_one=True, study_reads=_READS_3A),
    LawEntry("III-B", "the law of Section III-B", "regulation",
             _scalar_example("example_b_controller", 0.3, 1.0, lam=1.0, delta=0.3), _study_3b,
             b_is_one=True, study_reads=_READS_3A + ("delta",)),
    LawEntry("III-C", "the law of Section III-C", "regulation",
             _scalar_example("example_c_controller", 0.3, "varying", lam=1.0, delta=0.3),
             _study_3c, nussbaum=True, study_reads=_READS_3A + ("delta", "xi0")),
    LawEntry("exact", "exact tracking", "tracking",
             _tracking_example("exact_tracking_controller", "sines", lam=0.5, k=1,
                               Gamma=1e-3, rho_hat0=-0.3), known_direction=True),
    LawEntry("nussbaum", "Nussbaum tracking", "tracking",
             _tracking_example("nussbaum_tracking_controller", "model", lam=0.5, k=1,
                               Gamma=1e-3), nussbaum=True),
    LawEntry("practical", "practical tracking", "tracking",
             _tracking_example("practical_tracking_controller", "model", lam=0.5,
                               delta=0.6, k=1, Gamma=1e-3, rho_hat0=-0.3, mu_max=100.0),
             known_direction=True),
    LawEntry("practical_nussbaum", "practical Nussbaum tracking", "tracking",
             _tracking_example("practical_nussbaum_tracking_controller", "sines", lam=0.5,
                               delta=0.6, k=1, Gamma=1e-3, mu_max=100.0), nussbaum=True),
    LawEntry("MRAC", "MRAC", "mrac", _mrac_example, known_direction=True),
]:
    register(_e)
del _e
