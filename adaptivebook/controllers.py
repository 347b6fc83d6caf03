"""0.2's name of :mod:`adaptivebook.laws.regulation` (the same module object: old code and
old pickles keep working)."""

import sys as _sys

from .laws import regulation as _module

_sys.modules[__name__] = _module
