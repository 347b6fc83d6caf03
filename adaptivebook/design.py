"""0.2's name of :mod:`adaptivebook.synthesis.design` (the same module object: old code and
old pickles keep working)."""

import sys as _sys

from .synthesis import design as _module

_sys.modules[__name__] = _module
