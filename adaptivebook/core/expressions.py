"""Expressions from text without evaluating it: an allow-listed parser.

``sympy.sympify`` and ``parse_expr`` end in Python's ``eval``: a string given
as an answer or a regressor can run code. :func:`parse` reads the text with
Python's :mod:`ast` (which only parses) and accepts an allow-listed tree:
numbers, the given names, ``+ - * / **``, unary ``+``/``-`` and calls of
known functions; anything else (attributes, subscripts, lambdas, keywords,
strings, comparisons ...) is refused before sympy sees it. :func:`to_expr`
turns a user's value (text, number, sympy object, list) into sympy the same
way, refusing booleans and complex numbers.
"""

from __future__ import annotations

import ast
import numbers

import numpy as np
import sympy as sp

from .validation import InputError, InputTypeError

__all__ = ["parse", "to_expr", "FUNCTIONS", "MAX_LENGTH"]

#: The functions a text may call, by name.
FUNCTIONS = {
    "sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "exp": sp.exp, "log": sp.log,
    "sqrt": sp.sqrt, "tanh": sp.tanh, "sinh": sp.sinh, "cosh": sp.cosh, "atan": sp.atan,
    "asinh": sp.asinh, "abs": sp.Abs, "Abs": sp.Abs, "erf": sp.erf, "sign": sp.sign,
}
#: Named constants a text may use.
CONSTANTS = {"pi": sp.pi, "E": sp.E}
#: Longest text accepted, characters (a regressor or an answer is short).
MAX_LENGTH = 2000
#: Largest integer exponent of a number (``9**9**9`` would take forever).
MAX_EXPONENT = 1000

_BINARY = {ast.Add: sp.Add, ast.Sub: lambda a, b: a - b, ast.Mult: sp.Mul,
           ast.Div: lambda a, b: a / b, ast.Pow: lambda a, b: a**b}


def _refuse(what, text, why):
    return InputError(f"{what} = {text!r} is not an expression of the allowed form: {why} "
                      "(allowed: numbers, the names " "of the problem, + - * / **, and "
                      f"{', '.join(sorted(set(FUNCTIONS) - {'Abs'}))})")


def parse(text: str, names: dict, *, what: str = "expression", unknown: str = "error"):
    """The sympy expression written in ``text``, built without evaluating any code.

    Parameters
    ----------
    text : str
        E.g. ``"x1**2*sin(x2) - 0.5*x2"``.
    names : dict
        Allowed names -> sympy symbols (e.g. the states).
    what : str
        How the text is called in error messages (``"regressor phi_2"``).
    unknown : {"error", "symbol"}
        An unknown name is refused, or becomes a plain ``Symbol`` (for a
        caller that reports unknown symbols itself).

    Examples
    --------
    >>> from adaptivebook.core.expressions import parse
    >>> import sympy as sp
    >>> x1 = sp.Symbol("x1")
    >>> parse("-x1**2*tanh(x1) + 0.5", {"x1": x1})
    -x1**2*tanh(x1) + 0.5
    >>> parse("__import__('os')", {"x1": x1})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: expression = "__import__('os')" is not ...
    """
    if not isinstance(text, str):
        raise InputTypeError(f"{what} must be a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise _refuse(what, text[:40] + "...", f"longer than {MAX_LENGTH} characters")
    if not text.strip():
        raise _refuse(what, text, "it is empty")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError) as err:
        raise _refuse(what, text, f"it does not parse ({type(err).__name__})") from None

    def build(node, depth=0):
        if depth > 100:
            raise _refuse(what, text, "nested too deeply")
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise _refuse(what, text, f"{v!r} is not a real number")
            if isinstance(v, float) and not np.isfinite(v):
                raise _refuse(what, text, f"{v!r} is not finite")
            return sp.Integer(v) if isinstance(v, int) else sp.Float(v)
        if isinstance(node, ast.Name):
            if node.id in names:
                return names[node.id]
            if node.id in CONSTANTS:
                return CONSTANTS[node.id]
            if unknown == "symbol" and not node.id.startswith("_"):
                return sp.Symbol(node.id)
            raise _refuse(what, text, f"{node.id!r} is not one of the names "
                                      f"{sorted(names)}")
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = build(node.operand, depth + 1)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            a, b = build(node.left, depth + 1), build(node.right, depth + 1)
            if isinstance(node.op, ast.Pow) and b.is_number and (
                    not b.is_real or bool(abs(b) > MAX_EXPONENT)):
                raise _refuse(what, text, f"the exponent {b} is not a real number of at "
                                          f"most {MAX_EXPONENT} in size")
            if isinstance(node.op, ast.Div) and b == 0:
                raise _refuse(what, text, "it divides by zero")
            return _BINARY[type(node.op)](a, b)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            fn = FUNCTIONS.get(node.func.id)
            if fn is None:
                raise _refuse(what, text, f"{node.func.id}() is not a known function")
            if node.keywords or len(node.args) != 1:
                raise _refuse(what, text, f"{node.func.id}() takes one argument")
            return fn(build(node.args[0], depth + 1))
        raise _refuse(what, text, f"{type(node).__name__} is not allowed")

    return build(tree.body)


def to_expr(value, names: dict, *, what: str = "expression", unknown: str = "error"):
    """A user's value as a sympy object: text parsed by :func:`parse`, numbers, sympy as is.

    Lists and tuples become a ``Matrix`` (rows of lists: a matrix). Booleans,
    complex numbers and other objects are refused, naming ``what``.

    Examples
    --------
    >>> from adaptivebook.core.expressions import to_expr
    >>> import sympy as sp
    >>> x1 = sp.Symbol("x1")
    >>> to_expr("0.0", {"x1": x1}), to_expr(2, {}), to_expr(x1 + 1, {})
    (0, 2, x1 + 1)
    >>> to_expr(True, {}, what="W1")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputTypeError: W1 = True is a bool, not an expression ...
    """
    if isinstance(value, (bool, np.bool_)):
        raise InputTypeError(f"{what} = {value!r} is a bool, not an expression (booleans are "
                             "not numbers here)")
    if isinstance(value, str):
        e = parse(value, names, what=what, unknown=unknown)
    elif isinstance(value, sp.MatrixBase):
        return value.applyfunc(lambda v: to_expr(v, names, what=what, unknown=unknown))
    elif isinstance(value, sp.Basic):
        e = value
    elif isinstance(value, (list, tuple)):
        items = [to_expr(v, names, what=what, unknown=unknown) for v in value]
        if items and all(isinstance(v, sp.MatrixBase) for v in items):
            return sp.Matrix([list(v) for v in items])
        return sp.Matrix(items)
    elif isinstance(value, numbers.Integral):
        e = sp.Integer(int(value))
    elif isinstance(value, numbers.Real):
        if not np.isfinite(float(value)):
            raise InputError(f"{what} = {value!r} is not finite")
        e = sp.Float(float(value))
    elif isinstance(value, numbers.Complex):
        raise InputTypeError(f"{what} = {value!r} is complex: the plant and the design are "
                             "real")
    else:
        raise InputTypeError(f"{what} must be a sympy expression, a number or a string, got "
                             f"{type(value).__name__}")
    return _zero_floats(e)


def _zero_floats(e):
    """Float zeros (``0.0``) as the exact zero, so that ``phi(0) = 0`` reads as zero."""
    if isinstance(e, sp.Float) and e.is_zero:
        return sp.Integer(0)
    if isinstance(e, sp.Basic) and e.has(sp.Float):
        return e.xreplace({f: sp.Integer(0) for f in e.atoms(sp.Float) if f.is_zero})
    return e
