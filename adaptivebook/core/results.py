"""The result type every law's dissipation check returns.

:func:`adaptivebook.evaluation.analysis.dissipation` (regulation and, through it, tracking),
:func:`adaptivebook.laws.tracking.dissipation` and
:func:`adaptivebook.laws.mrac.mrac_dissipation` all return a :class:`Dissipation`:
one declared set of fields, read as attributes (``d.relative_margin``) or as
keys (``d["relative_margin"]``); a field this law does not have is an
``AttributeError`` (so ``hasattr`` works) or a ``KeyError``.

Examples
--------
>>> from adaptivebook.core.results import Dissipation
>>> import numpy as np
>>> d = Dissipation.from_D(np.array([1.0, 0.5, 0.5]), np.array([0.0, 0.0, 1e-9]),
...                        dissipated=0.5)
>>> d.margin, d.relative_margin, hasattr(d, "x")
(1e-09, 1e-09, False)
"""

from __future__ import annotations

import numpy as np

FIELDS = {
    "V": "V(t) along the run (the proof's Lyapunov function)",
    "D": "V(t) - V(0) - int_0^t (the proven bound of V'): never increasing when the "
         "inequality holds",
    "V0": "V(0)",
    "margin": "max_{t1 < t2} D(t2) - D(t1): 0 when the inequality holds",
    "relative_margin": "margin / V(0)",
    "dissipated": "int_0^tf of what the proof dissipates (sum k_i s_i^2 or e'Qe)",
    "margin_vs_dissipated": "margin / dissipated: the fair scale when V(0) is dominated by "
                            "the estimation error",
    "claimed": "True when the paper's (or the design's) inequality applies to this loop",
    "why_not": "why it is measured, not claimed (empty when claimed)",
}


class Dissipation(dict):
    """Result of a dissipation check: attributes and keys (see :data:`FIELDS`)."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(
                f"this dissipation result has no field {name!r}; it has "
                f"{', '.join(sorted(self))}") from None

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(self))

    @classmethod
    def from_D(cls, V, D, dissipated: float, **fields) -> Dissipation:
        """The common fields from ``V`` and ``D`` on the samples, plus ``fields``."""
        V, D = np.asarray(V, float), np.asarray(D, float)
        margin = float(np.max(D - np.minimum.accumulate(D))) if D.size else 0.0
        V0 = float(V[0])
        out = cls(V=V, D=D, V0=V0, margin=margin,
                  relative_margin=margin / V0 if V0 > 0 else margin,
                  dissipated=float(dissipated),
                  margin_vs_dissipated=margin / dissipated if dissipated > 0 else margin,
                  claimed=True, why_not="")
        out.update(fields)
        return out
