"""0.2's name of :mod:`adaptivebook.core.engine` (the same module object: old code and
old pickles keep working)."""

import sys as _sys

from .core import engine as _module

_sys.modules[__name__] = _module
