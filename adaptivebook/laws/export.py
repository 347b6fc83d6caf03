r"""A controller's law in reusable form: generated C, with its inputs and outputs named.

:func:`law_c_source` gives, and :func:`write_law_c` writes, a C file that evaluates a
controller adaptivebook built (any kind: regulation, tracking, MRAC) from the same
expression graph the simulator runs: CasADi's code generation of the law's two graphs
(``step``: the control :math:`u` and the estimators' derivatives; ``out``: the
controller's outputs), with a header comment naming every input and output in order
and the constant vector under the controller's params as a C array. The file needs
only ``math.h``; compile it into your own code or a shared library
(``cc -O1 -fPIC -shared law.c -o law.so -lm``).

The generated functions follow CasADi's calling convention,
``int NAME(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w,
int mem)`` with ``arg[0]`` the flat input and ``res[0]`` the flat output (``NAME_work``
gives the sizes of ``iw`` and ``w``), and ``NAME_eval(const double* in, double* out)``, a
plain wrapper that allocates nothing (its work array is static: one call at a time).

Examples
--------
>>> import adaptivebook as ab
>>> from adaptivebook.laws.export import law_c_source
>>> ctrl = ab.theorem1_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=1,
...                               Gamma=1e-3, rho_hat0=-0.3)
>>> src = law_c_source(ctrl, name="wing_law")
>>> "int wing_law_step_eval(const double* in, double* out)" in src
True
>>> print(src.splitlines()[3])
 * inputs (flat, 18 entries): t, x1, x2, theta_hat1, theta_hat2, rho_hat, p[0..11]
"""

from __future__ import annotations

import re
from pathlib import Path

import casadi as ca
import numpy as np

from ..core.validation import InputError, InputTypeError
from .base import GraphLaw, law_of

__all__ = ["law_c_source", "write_law_c", "law_signature"]

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}$")


def _law(controller) -> GraphLaw:
    law = law_of(controller)
    if not isinstance(law, GraphLaw):
        raise InputTypeError(
            f"controller={getattr(controller, 'name', controller)!r} is not a controller "
            "adaptivebook built (theorem1_controller, a tracking or MRAC factory ...): only "
            "their laws are expression graphs that can be written as C")
    return law


def _pnames_flat(law) -> list[str]:
    out = []
    for name, size in law.pnames:
        out += [name] if size == 1 else [f"{name}[{j}]" for j in range(size)]
    return out


def law_signature(controller) -> dict:
    """The flat input and the two outputs of the law's graphs, by name, in order.

    ``inputs``: ``t``, the controller's inputs (the plant's states; a tracking law's
    reference signals too), its states, then the constants ``p`` (named by
    ``constants``, in the order of the law's ``pnames``; ``mu_max`` is held as the
    freezing time :math:`T = \\ln(\\mu_\\max)/\\lambda`). ``step``: ``u``, the
    states' derivatives, then the law's dissipation integrands; ``out``: the
    controller's outputs. ``p``: the constant vector under the controller's params.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> from adaptivebook.laws.export import law_signature
    >>> sig = law_signature(ab.theorem2_controller(ab.wingrock_system(), lam=0.6, delta=0.6,
    ...                                            k=1, Gamma=1e-3))
    >>> sig["step"][:4], sig["constants"][:3]
    (['u', "theta_hat1'", "theta_hat2'", "xi'"], ['k[0]', 'k[1]', 'lam'])
    """
    law = _law(controller)
    step = ["u"] + [f"{s}'" for s in law.states]
    n_step = int(law.graphs[0].n_out)
    step += [f"step[{j}]" for j in range(len(step), n_step)]
    return {"inputs": ["t", *law.inputs, *law.states],
            "constants": _pnames_flat(law),
            "step": step, "out": list(law.outputs),
            "p": np.asarray(law.pvector(dict(controller.params)), float)}


def _c_name(name: str) -> str:
    if not isinstance(name, str) or not _NAME.match(name):
        raise InputError(f"name={name!r} must be a C identifier (letters, digits, _; not "
                         "starting with a digit; at most 64 characters): it prefixes the "
                         "generated functions")
    return name


def law_c_source(controller, name: str | None = None) -> str:
    r"""The C source of a controller's law (see the module docstring); ``name`` prefixes
    the functions ``<name>_step`` and ``<name>_out`` (default: the controller's name).

    Examples
    --------
    >>> import adaptivebook as ab
    >>> from adaptivebook.laws.export import law_c_source
    >>> src = law_c_source(ab.theorem2_controller(ab.wingrock_system(), lam=0.6, delta=0.6,
    ...                                           k=1, Gamma=1e-3), name="t2")
    >>> "const double t2_p[" in src, "int t2_out(" in src
    (True, True)
    """
    law = _law(controller)
    name = _c_name(controller.name if name is None else name)
    sig = law_signature(controller)
    step, out = law.graphs
    x = step.graph.sx_in(0)
    fns = [ca.Function(f"{name}_step", [x], step.graph.call([x])),
           ca.Function(f"{name}_out", [x], out.graph.call([x]))]
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False, "with_mem": False})
    for f in fns:
        gen.add(f)
    body = gen.dump()
    n_in = int(step.n_in)
    n_p = len(sig["constants"])
    ins = sig["inputs"] + ([f"p[0..{n_p - 1}]"] if n_p else [])
    p = sig["p"]
    head = [
        "/* The law of the controller '" + controller.name + "' (" + law.title
        + "), generated by adaptivebook from the graph its simulations run.",
        f" * {name}_step(in) = [u, the states' derivatives, ...]; {name}_out(in) = the "
        "controller's outputs.",
        " * Both read one flat input; p is the constant vector (values below).",
        f" * inputs (flat, {n_in} entries): " + ", ".join(ins),
        " * constants p: " + ", ".join(sig["constants"]),
        f" * {name}_step outputs ({int(step.n_out)}): " + ", ".join(sig["step"]),
        f" * {name}_out outputs ({int(out.n_out)}): " + ", ".join(sig["out"]),
        " */",
    ]
    consts = ", ".join(repr(float(v)) if np.isfinite(v) else ("1e308" if v > 0 else "-1e308")
                       for v in p)
    tail = ["\n/* the constants under the controller's params, in the order above */",
            f"const double {name}_p[{max(n_p, 1)}] = {{{consts or '0.0'}}};"]
    for f in fns:
        fn = f.name()
        sz_arg, sz_res, sz_iw, sz_w = f.sz_arg(), f.sz_res(), f.sz_iw(), f.sz_w()
        tail += [
            f"\n/* {fn} on one flat input and output (no allocation) */",
            f"int {fn}_eval(const double* in, double* out) {{",
            f"  const casadi_real* arg[{max(sz_arg, 1)}] = {{in}};",
            f"  casadi_real* res[{max(sz_res, 1)}] = {{out}};",
            f"  casadi_int iw[{max(sz_iw, 1)}];",
            f"  static casadi_real w[{max(sz_w, 1)}];",
            f"  return {fn}(arg, res, iw, w, 0);",
            "}",
        ]
    return "\n".join(head) + "\n" + body + "\n".join(tail) + "\n"


def write_law_c(controller, path, name: str | None = None) -> Path:
    r"""Write :func:`law_c_source` of ``controller`` to ``path`` (a ``.c`` file); returns it.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import adaptivebook as ab
    >>> from adaptivebook.laws.export import write_law_c
    >>> ctrl = ab.theorem1_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=1,
    ...                               Gamma=1e-3, rho_hat0=-0.3)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_law_c(ctrl, pathlib.Path(d) / "law.c")
    ...     p.name, p.read_text().startswith("/* The law")
    ('law.c', True)
    """
    path = Path(path)
    if path.suffix != ".c":
        raise InputError(f"path={str(path)!r} must end in .c (a C source file)")
    source = law_c_source(controller, name)
    path.write_text(source)
    return path
