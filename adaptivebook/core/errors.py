"""The errors every layer raises: one hierarchy.

* :class:`~adaptivebook.core.validation.InputError` (a ``ValueError``) and
  :class:`~adaptivebook.core.validation.InputTypeError` (a ``TypeError``): bad input,
  refused before any work, naming the parameter (defined in
  :mod:`adaptivebook.core.validation`);
* :class:`SimulationError` (a ``RuntimeError``): a run failed; ``t`` says when and
  ``signal`` in which quantity. Tracking's and MRAC's errors are subclasses, so
  ``except ab.SimulationError`` catches a failure of any loop kind.

An exception raised inside a user's own callable (a ``Custom`` signal, a plant
of their own) during a run is not one of these: it reaches the caller as the
user's own exception, with a note saying when the right-hand side raised it.

Examples
--------
>>> import adaptivebook as ab
>>> err = ab.SimulationError("x1 is nan at t=1.5 s", t=1.5, signal="x1")
>>> (err.t, err.signal, isinstance(err, RuntimeError))
(1.5, 'x1', True)
"""

from __future__ import annotations


class SimulationError(RuntimeError):
    """The simulation failed; the message says when (``t``) and in which signal (``signal``)."""

    def __init__(self, message, t=None, signal=None):
        super().__init__(message)
        self.t, self.signal = t, signal

    def __reduce__(self):  # pickles across worker processes with t and signal
        return (type(self), (str(self), self.t, self.signal))
