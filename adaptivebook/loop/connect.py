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

import warnings

import control as ct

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
    with warnings.catch_warnings():  # e.g. reference derivatives a law of low order leaves
        warnings.filterwarnings("ignore", message="Unused", category=UserWarning)
        loop = ct.interconnect(systems, connections=connections, outlist=outlist,
                               outputs=outputs, inplist=[], inputs=[], name=name)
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
