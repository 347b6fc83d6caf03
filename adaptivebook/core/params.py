"""Params: the ones in effect in a run, and a cache keyed by value that every law uses.

A law turns python-control ``params`` (``ctrl_k``, ``ctrl_Gamma`` ...) into the
checked constant vector its graphs read. Checking on every right-hand-side call
would dominate a run, so the result is cached; the key is the *values* (types,
shapes and bytes of arrays), never ``id()``: a fresh float equal to the last one
hits, a changed value or an array mutated in place misses. Values of a type it
cannot compare by value (objects, object arrays) are never cached.

Examples
--------
>>> from adaptivebook.core.params import ParamsCache
>>> cache = ParamsCache()
>>> calls = []
>>> def build():
...     calls.append(1)
...     return 2.0
>>> cache.get((0.5, [1, 2]), build), cache.get((float("0.5"), [1, 2]), build)
(2.0, 2.0)
>>> len(calls)
1
"""

from __future__ import annotations

import numpy as np

_SCALARS = (bool, int, float, complex, str, bytes, type(None))


def _immutable(value) -> bool:
    """The same object cannot have changed value: a scalar or a read-only array."""
    return isinstance(value, _SCALARS) or (
        isinstance(value, np.ndarray) and not value.flags.writeable and value.dtype.kind != "O")


def frozen(params: dict) -> dict:
    """``params`` with every array a read-only copy (a law's own params).

    A controller's params are its design: changing one goes through ``params=``
    of :func:`~adaptivebook.sim.simulator` (or a new controller), never through an
    array mutated in place, which python-control and the caches would not see.

    Examples
    --------
    >>> from adaptivebook.core.params import frozen
    >>> import numpy as np
    >>> p = frozen({"ctrl_k": np.array([1.0, 2.0]), "ctrl_lam": 0.5})
    >>> p["ctrl_k"][0] = 3.0
    Traceback (most recent call last):
    ...
    ValueError: assignment destination is read-only
    """
    out = {}
    for key, value in params.items():
        if isinstance(value, np.ndarray):
            value = value.copy()
            value.flags.writeable = False
        out[key] = value
    return out


def value_key(value):
    """A key equal for equal values (and types), or ``None`` when ``value`` has none.

    Examples
    --------
    >>> from adaptivebook.core.params import value_key
    >>> value_key(1.5) == value_key(float("1.5")), value_key(1) == value_key(True)
    (True, False)
    >>> import numpy as np
    >>> a = np.eye(2)
    >>> k = value_key(a); a[0, 0] = 3.0; k == value_key(a)
    False
    """
    if isinstance(value, _SCALARS):
        return (type(value), value)
    if isinstance(value, np.generic):
        return (type(value), value.item()) if value.dtype.kind != "O" else None
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "O":
            return None
        return (np.ndarray, value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, (list, tuple)):
        parts = tuple(value_key(v) for v in value)
        return None if any(p is None for p in parts) else (type(value), parts)
    return None


class ParamsCache:
    """The last params values and what was computed from them (one entry).

    The entry is replaced as one tuple, so a concurrent reader never sees half
    an update. It is not pickled (a law rebuilds it on first use).
    """

    __slots__ = ("_entry",)

    def __init__(self):
        self._entry = None

    def get(self, values, compute):
        """``compute()`` unless ``values`` equal the last call's (then its result).

        Fast path: the very objects of the last call (held by the entry, so their
        ids cannot be reused) when none of them can change value (immutable
        scalars, read-only arrays); anything else is compared by value.
        """
        values = tuple(values)
        entry = self._entry
        if entry is not None:
            objs, ids, fixed, key, out = entry
            if fixed and tuple(map(id, values)) == ids:
                return out
            new_key = value_key(values)
            if new_key is not None and new_key == key:
                self._entry = (values, tuple(map(id, values)),
                               all(map(_immutable, values)), key, out)  # fast next time
                return out
        key = value_key(values)
        out = compute()
        if key is not None:
            self._entry = (values, tuple(map(id, values)), all(map(_immutable, values)), key,
                           out)
        return out

    def clear(self):
        """Forget the entry (the next use computes it again)."""
        self._entry = None

    def __reduce__(self):
        return (ParamsCache, ())


def run_params(loop, params=None) -> dict:
    """Every param in effect in a run: each subsystem's, the loop's, then the overrides.

    What ``res.params`` holds after :func:`simulate` (python-control merges the
    params of all subsystems into one dict the same way).

    Examples
    --------
    >>> from adaptivebook.core.params import run_params
    >>> import adaptivebook as ab
    >>> p = run_params(ab.paper.section5_loops()["Theorem2"], {"ctrl_Gamma": 0.01})
    >>> p["ctrl_Gamma"], p["ctrl_lam"]
    (0.01, 0.6)
    """
    merged = {}
    for sub in getattr(loop, "syslist", None) or []:
        merged.update(getattr(sub, "params", None) or {})
    merged.update(getattr(loop, "params", None) or {})
    merged.update(params or {})
    return merged


def merged_params(loop, sub, params=None) -> dict:
    """The params python-control hands subsystem ``sub``: its own, the loop's, the overrides.

    Examples
    --------
    >>> from adaptivebook.core.params import merged_params
    >>> import adaptivebook as ab
    >>> loop = ab.paper.section5_loops()["Theorem1"]
    >>> merged_params(loop, ab.loop_parts(loop)[1], {"ctrl_lam": 0.3})["ctrl_lam"]
    0.3
    """
    merged = dict(sub.params)
    merged.update(getattr(loop, "params", None) or {})
    merged.update(params or {})
    return merged
