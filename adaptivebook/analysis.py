"""0.2's name of :mod:`adaptivebook.evaluation.analysis` (the same module object: old code and
old pickles keep working)."""

import sys as _sys

from .evaluation import analysis as _module

_sys.modules[__name__] = _module
