"""The one loop class: every loop adaptivebook builds, with its parts as attributes.

Regulation (:func:`~adaptivebook.sim.simulator.closed_loop`), tracking
(:func:`~adaptivebook.laws.tracking.tracking_loop`) and MRAC
(:func:`~adaptivebook.laws.mrac.mrac_loop`) loops are all a :class:`Loop`: a
python-control ``InterconnectedSystem`` (usable in ``ct.interconnect`` and
``ct.input_output_response`` as any other) that also knows its plant,
controller, reference, command and blocks, and pickles by rebuilding itself
from them. :func:`connect` is the one place that interconnects them and names
the loop's outputs.
"""

from __future__ import annotations

import threading
import warnings

import control as ct
import numpy as np

from ..core.params import value_key
from ..core.validation import InputError

__all__ = ["Loop", "KINDS", "connect", "loop_of"]

KINDS = ("regulation", "tracking", "mrac")
"""The loop kinds, one per law family."""


class Loop(ct.InterconnectedSystem):
    """A closed loop built by adaptivebook, of any kind.

    Identical to python-control's ``InterconnectedSystem`` (same states,
    outputs and dynamics), plus its parts as attributes and a pickle that
    rebuilds the interconnection (python-control's holds local functions).

    Attributes
    ----------
    kind : {"regulation", "tracking", "mrac"}
        Which law family closes the loop.
    plant, controller : control.NonlinearIOSystem
    reference, command : control.InputOutputSystem or None
        The reference generator and its command ``r`` (tracking, MRAC).
    actuator, sensor : tuple of systems
        Blocks between ``u`` and the plant, and between the plant and the controller.
    check_assumptions : bool
        Whether :func:`~adaptivebook.sim.simulator.simulate` rechecks the
        assumptions of the paper over ``[t0, tf]``.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> loop = ab.paper.section5_loops()["Theorem2"]
    >>> loop.kind, loop.plant.name, loop.controller.name, loop.reference
    ('regulation', 'plant', 'ctrl', None)
    """

    kind = "regulation"
    plant = controller = reference = command = None
    actuator = sensor = ()
    check_assumptions = True
    _rebuild_with = None
    _params_at_build = None

    @property
    def signal(self):
        r""":math:`r(t)` of the command when it is an adaptivebook signal, else ``None``."""
        info = getattr(self.command, "_adaptivebook", None) or {}
        return info.get("signal")

    def parts(self) -> dict:
        """The parts as a dict: ``plant``, ``controller``, ``reference``, ``command``,
        ``actuator``, ``sensor``."""
        return {"plant": self.plant, "controller": self.controller,
                "reference": self.reference, "command": self.command,
                "actuator": list(self.actuator), "sensor": list(self.sensor)}

    def check_params_unchanged(self) -> None:
        """Refuse a run after a part's ``params`` changed since the loop was built.

        python-control copies every part's params into the loop when it is built,
        so a later ``controller.params[...] = ...`` (or ``controller.params = {...}``)
        would be silently ignored; instead this raises, saying what to do.
        """
        for part, key in (self._params_at_build or {}).items():
            now = _params_key(getattr(self, part).params)
            if now != key:
                sys = getattr(self, part)
                raise InputError(
                    f"{sys.name}.params changed after the loop {self.name!r} was built: the "
                    "loop holds the params it was built with (python-control copies them), "
                    "so the change would be ignored. Pass the new values to simulate("
                    "..., params={...}) or build the loop again")

    def __reduce__(self):
        build, kwargs = self._rebuild_with
        return (_rebuild, (build, kwargs, self.name, dict(self.params or {}),
                           self.check_assumptions))


def _params_key(params) -> tuple:
    """Equal for equal params (by value; an object without a value key by identity)."""
    out = []
    for k, v in sorted((params or {}).items(), key=lambda kv: str(kv[0])):
        key = value_key(v)
        out.append((str(k), key if key is not None else ("id", id(v))))
    return tuple(out)


def _rebuild(build, kwargs, name, params, check_assumptions):
    loop = build(**kwargs, name=name)
    loop.check_assumptions = bool(check_assumptions)
    loop.params = params
    return loop


def connect(kind: str, systems, connections, *, name: str, rebuild, plant, controller,
            reference=None, command=None, actuator=(), sensor=(),
            check_assumptions: bool = True) -> Loop:
    """Interconnect ``systems`` by ``connections`` into a :class:`Loop` with no external input.

    The loop's outputs are every output of every system: the first system to
    give a name keeps it, a later one is ``<system>_<name>``, and the blocks'
    (``actuator``, ``sensor``) are always ``<block>_<name>``. ``rebuild`` is
    ``(builder, kwargs)``: ``builder(**kwargs, name=...)`` builds the loop
    again (its pickle).

    Examples
    --------
    >>> import adaptivebook as ab
    >>> from adaptivebook.loop.connect import connect
    >>> plant = ab.scalar_system().plant(theta=1.0, b=1.0)
    >>> ctrl = ab.example_a_controller(lam=1.0)
    >>> loop = connect("regulation", [plant, ctrl], [["plant.u", "ctrl.u"], ["ctrl.x", "plant.x"]],
    ...                name="l", rebuild=(ab.closed_loop, {"plant": plant, "controller": ctrl}),
    ...                plant=plant, controller=ctrl)
    >>> loop.output_labels[:3], loop.kind
    (['x', 'u', 's'], 'regulation')
    """
    systems = list(systems)
    names = [s.name for s in systems]
    if len(set(names)) != len(names):
        raise ValueError(f"the loop's systems need distinct names, got {names}")
    blocks = [*actuator, *sensor]
    outlist, outputs, seen = [], [], set()
    for blk in [s for s in systems if not any(s is b for b in blocks)] + blocks:
        is_block = any(blk is b for b in blocks)
        for s in blk.output_labels:
            outlist.append(f"{blk.name}.{s}")
            outputs.append(s if s not in seen and not is_block else f"{blk.name}_{s}")
            seen.add(s)
    key = _shape_key(systems, connections, outlist, outputs, name)
    with _SHAPES_LOCK:
        template = _SHAPES.get(key) if key is not None else None
    if template is not None:
        loop = _like(template, systems)
    else:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            loop = ct.interconnect(systems, connections=connections, outlist=outlist,
                                   outputs=outputs, inplist=[], inputs=[], name=name)
        # e.g. reference derivatives a law of low order leaves; any other warning is shown
        # (and that shape is interconnected anew each time, to show it each time)
        shown = [w for w in caught if not (issubclass(w.category, UserWarning)
                                           and str(w.message).startswith("Unused"))]
        for w in shown:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        if key is not None and not shown and type(loop) is ct.InterconnectedSystem:
            with _SHAPES_LOCK:  # loops built in threads: one eviction at a time
                if len(_SHAPES) >= _SHAPES_MAX:
                    _SHAPES.pop(next(iter(_SHAPES)))
                _SHAPES[key] = loop
            loop = _like(loop, systems)  # the template itself stays python-control's
    loop.__class__ = Loop  # the same object, with its parts and a pickle that rebuilds it
    loop.kind = kind
    loop.plant, loop.controller = plant, controller
    loop.reference, loop.command = reference, command
    loop.actuator, loop.sensor = tuple(actuator), tuple(sensor)
    loop.check_assumptions = bool(check_assumptions)
    loop._rebuild_with = rebuild
    loop._params_at_build = {part: _params_key(getattr(loop, part).params)
                             for part in ("plant", "controller")}
    return loop


#: interconnections by shape (:func:`_shape_key`): a study builds one loop a run from new
#: plant objects of one shape, and ``ct.interconnect`` parses every connection and output
#: name again each time (0.37 of 0.42 ms of a Section V ``closed_loop``)
_SHAPES: dict = {}
_SHAPES_MAX = 64
_SHAPES_LOCK = threading.Lock()


def _shape_key(systems, connections, outlist, outputs, name):
    """What ``ct.interconnect`` reads of ``systems`` and the connections, or ``None`` (no
    reuse): nonlinear systems (no LTI part), each object once."""
    if len({id(s) for s in systems}) != len(systems):
        return None  # python-control copies a repeated object
    parts = []
    for s in systems:
        if not isinstance(s, ct.NonlinearIOSystem) or isinstance(s, ct.LTI):
            return None  # an LTI part converts, or makes a linear loop
        parts.append((s.name, tuple(s.input_labels), tuple(s.output_labels),
                      tuple(s.state_labels), s.dt))
    try:
        conns = tuple(tuple(c) for c in connections)
        key = (tuple(parts), conns, tuple(outlist), tuple(outputs), name)
        hash(key)
    except TypeError:
        return None
    return key


def _like(template, systems):
    """A python-control interconnection of ``systems`` equal to ``template`` but its
    subsystems and params: what ``ct.interconnect`` builds from systems of its shape."""
    loop = ct.InterconnectedSystem.__new__(ct.InterconnectedSystem)
    for k, v in template.__dict__.items():  # each container the loop's own
        loop.__dict__[k] = (v.copy() if isinstance(v, (dict, list, np.ndarray)) else v)
    loop.syslist = list(systems)
    params = {}
    for sys in loop.syslist:  # as InterconnectedSystem merges them
        params = params | sys.params
    loop.params, loop._current_params = params.copy(), params.copy()

    def updfcn(t, x, u, params):
        loop._update_params(params)
        return loop._rhs(t, x, u)

    def outfcn(t, x, u, params):
        loop._update_params(params)
        return loop._out(t, x, u)
    loop.updfcn, loop.outfcn = updfcn, outfcn
    return loop


def loop_of(loop) -> Loop:
    """``loop`` itself when adaptivebook built it; else a ValueError.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> from adaptivebook.loop.connect import loop_of
    >>> loop_of(ab.paper.section5_loops()["Theorem1"]).kind
    'regulation'
    """
    if not isinstance(loop, Loop):
        raise ValueError(f"{getattr(loop, 'name', type(loop).__name__)!r} was not built by "
                         "adaptivebook.closed_loop (or tracking_loop, mrac_loop)")
    return loop
