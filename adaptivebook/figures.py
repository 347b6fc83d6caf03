"""0.2's name of :mod:`adaptivebook.apps.figures` (the same module object: old code and
old pickles keep working)."""

import sys as _sys

from .apps import figures as _module

_sys.modules[__name__] = _module
