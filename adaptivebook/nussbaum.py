"""0.2's name of :mod:`adaptivebook.model.nussbaum` (the same module object: old code and
old pickles keep working)."""

import sys as _sys

from .model import nussbaum as _module

_sys.modules[__name__] = _module
