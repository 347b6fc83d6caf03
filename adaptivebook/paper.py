"""0.2's name of :mod:`adaptivebook.apps.paper` (the same module object: old code and
old pickles keep working)."""

import sys as _sys

from .apps import paper as _module

_sys.modules[__name__] = _module
