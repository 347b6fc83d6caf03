"""Expressions from text without evaluating it: an allow-listed parser.

``sympy.sympify`` and ``parse_expr`` end in Python's ``eval``: a string given
as an answer or a regressor can run code. :func:`parse` reads the text with
Python's :mod:`ast` (which only parses) and accepts an allow-listed tree:
numbers, the given names, ``+ - * / **``, unary ``+``/``-`` and calls of
known functions; anything else (attributes, subscripts, lambdas, keywords,
strings, comparisons ...) is refused before sympy sees it. :func:`to_expr`
turns a user's value (text, number, sympy object, list) into sympy the same
way, refusing booleans and complex numbers.

Values are bounded as well as exponents: before a power, product or sum is
built, a cheap bound of its size is taken from the bounds of its parts, and
the text is refused (one message, naming the part) when the number has more
than :data:`MAX_DIGITS` digits, when its expansion would have more than
:data:`MAX_TERMS` terms, or when its degree exceeds :data:`MAX_DEGREE`
(``((9**999)**999)**999``, ``((x1+1)**1000)**1000`` or a sum of eight names
to the 1000th would otherwise take minutes to build, expand or compare). A
sympy expression given as such is bounded the same way (its tree is walked).
"""

from __future__ import annotations

import ast
import math
import numbers

import numpy as np
import sympy as sp

from .validation import InputError, InputTypeError

__all__ = ["parse", "to_expr", "bound", "FUNCTIONS", "MAX_LENGTH", "MAX_DIGITS",
           "MAX_TERMS", "MAX_DEGREE"]

FUNCTIONS = {
    "sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "exp": sp.exp, "log": sp.log,
    "sqrt": sp.sqrt, "tanh": sp.tanh, "sinh": sp.sinh, "cosh": sp.cosh, "atan": sp.atan,
    "asinh": sp.asinh, "abs": sp.Abs, "Abs": sp.Abs, "erf": sp.erf, "sign": sp.sign,
}
"""The functions a text may call, by name."""
#: Named constants a text may use.
CONSTANTS = {"pi": sp.pi, "E": sp.E}
MAX_LENGTH = 2000
"""Longest text accepted, characters (a regressor or an answer is short)."""
#: Largest integer exponent of a number (``9**9**9`` would take forever).
MAX_EXPONENT = 1000
MAX_DIGITS = 4000
"""Most decimal digits of any number an expression builds (below Python's own 4300-digit limit of
``str(int)``, so that every accepted value prints).
"""
MAX_TERMS = 2000
"""Most terms an expression may have once expanded (``(x1 + 1)**1000`` has 1001; comparing an answer
of 2000 terms with ``expand``/``cancel`` takes seconds).
"""
MAX_DEGREE = 10_000
"""Highest total degree (a function call counts as one name): ``cancel`` of degree-:math:`10^4`
polynomials takes about 0.4 s, of :math:`10^5` about 7 s.
"""

_BINARY = {ast.Add: sp.Add, ast.Sub: lambda a, b: a - b, ast.Mult: sp.Mul,
           ast.Div: lambda a, b: a / b, ast.Pow: lambda a, b: a**b}


class _Size:
    r"""A cheap upper bound of an expression's size, from the bounds of its parts.

    ``digits``: decimal digits of its largest number (coefficients included);
    ``degree``: total degree in the names (a function call counts as a name);
    ``terms``: :math:`\log_{10}` of the number of terms once expanded;
    ``names``: the names and calls it contains (a polynomial of degree
    :math:`D` in :math:`k` of them has at most :math:`\binom{D + k}{k}` terms).
    """

    __slots__ = ("digits", "degree", "terms", "names")

    def __init__(self, digits=0.0, degree=0.0, terms=0.0, names=frozenset()):
        self.digits, self.degree, self.names = float(digits), float(degree), names
        k = len(names)
        if k and terms > 0:  # the terms of a polynomial of this degree in these names
            d = math.floor(self.degree)
            terms = min(terms, (math.lgamma(d + k + 1) - math.lgamma(d + 1)
                                - math.lgamma(k + 1)) / math.log(10))
        self.terms = max(float(terms), 0.0)

    @property
    def numeric(self):
        return self.degree == 0

    def add(self, other, count=2):
        hi, lo = max(self.terms, other.terms), min(self.terms, other.terms)
        return _Size(max(self.digits, other.digits) + math.log10(count),
                     max(self.degree, other.degree),
                     0.0 if self.numeric and other.numeric
                     else hi + math.log10(1 + 10 ** (lo - hi)), self.names | other.names)

    def mul(self, other):
        return _Size(self.digits + other.digits, self.degree + other.degree,
                     self.terms + other.terms, self.names | other.names)

    def power(self, exponent, p):
        """``self ** e`` for an exponent of size ``exponent`` and magnitude at most ``p``."""
        n = math.floor(p)
        terms = 0.0
        if not self.numeric and n >= 1 and self.terms > 0:
            t = 10 ** min(self.terms, 300.0)  # multinomial: C(n + t - 1, t - 1) terms
            terms = (math.lgamma(n + t) - math.lgamma(n + 1) - math.lgamma(t)) / math.log(10)
        # coefficients of (sum of t terms of <= 10**d)**n are at most t**n 10**(n d)
        digits = p * self.digits + n * self.terms
        return _Size(max(digits, exponent.digits), self.degree * p, terms,
                     self.names | exponent.names)

    def call(self, name, key):
        """``name(self)``: an atom ``key`` of degree 1 (0 for a number); exp grows digits."""
        digits = self.digits
        if self.numeric and name in ("exp", "sinh", "cosh"):
            digits = 10 ** min(self.digits, 300.0) / math.log(10)
        if self.numeric:
            return _Size(digits)
        return _Size(digits, 1.0, 0.0, frozenset([key]))

    def too_big(self):
        """Why this is too big to build, expand or compare, or ``None``."""
        if self.terms > math.log10(MAX_TERMS):
            return (f"about {_fmt(10 ** self.terms) if self.terms < 300 else 'over 1e300'} "
                    "terms once expanded "
                    f"(at most {MAX_TERMS})")
        if self.degree > MAX_DEGREE:
            return f"degree {_fmt(self.degree)} (at most {MAX_DEGREE})"
        if self.digits > MAX_DIGITS:
            return f"a number of about {_fmt(self.digits)} digits (at most {MAX_DIGITS})"
        return None


def _fmt(v):
    return f"{v:.0f}" if v < 1e6 else f"{v:.2g}"


def _number_size(v):
    """The size of a sympy number (exact digits of integers and rationals)."""
    if v.is_zero:
        return _Size()
    if isinstance(v, sp.Rational):
        p, q = abs(int(v.p)), int(v.q)
        return _Size(max(p.bit_length(), q.bit_length()) * math.log10(2))
    try:
        m = abs(float(v))
    except (TypeError, OverflowError):  # an mpmath Float beyond float64
        return _Size(float(MAX_DIGITS) + 1)
    if m == 0 or not math.isfinite(m):
        return _Size(0.0 if m == 0 else float(MAX_DIGITS) + 1)
    return _Size(abs(math.log10(m)))


def _leaf(name):
    return _Size(0.0, 1.0, 0.0, frozenset([name]))

_SIZE_CONSTANT = _Size(0.5)  # pi, E


def _exponent_magnitude(e, size):
    """:math:`|e|` for a numeric exponent, else the bound of its coefficients."""
    if size.numeric:
        try:
            return abs(float(e))
        except (TypeError, OverflowError):
            return 10 ** min(size.digits, 300.0)
    return 10 ** min(size.digits, 300.0)


def bound(expr, *, what: str = "expression"):
    """Refuse a sympy expression too large to expand or compare; return its size bound.

    The bound is structural and cheap (one walk of the tree): the digits of
    its numbers, its degree and the terms it would have once expanded, each
    against :data:`MAX_DIGITS`, :data:`MAX_DEGREE` and :data:`MAX_TERMS`.

    Parameters
    ----------
    expr : sympy.Basic
        The expression (a matrix: each entry).
    what : str
        How it is called in the error message.

    Raises
    ------
    InputError
        Naming ``what`` and the bound that failed.

    Examples
    --------
    >>> import sympy as sp
    >>> from adaptivebook.core.expressions import bound
    >>> x1, x2 = sp.symbols("x1 x2")
    >>> bound((x1 + x2)**3).terms > 0
    True
    >>> bound(sp.Add(*sp.symbols("y1:9"))**1000, what="W1")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: W1 is too large to expand or compare: ...
    """
    if isinstance(expr, sp.MatrixBase):
        sizes = [bound(e, what=what) for e in expr]
        return max(sizes, key=lambda z: z.terms) if sizes else _Size()
    memo: dict = {}

    def walk(e):
        if e in memo:
            return memo[e]
        if isinstance(e, sp.Number):
            z = _number_size(e)
        elif isinstance(e, sp.NumberSymbol):
            z = _SIZE_CONSTANT
        elif isinstance(e, sp.Symbol) or not e.args:
            z = _leaf(e) if e.free_symbols else _Size()
        elif isinstance(e, sp.Add):
            z = walk(e.args[0])
            for a in e.args[1:]:
                z = z.add(walk(a))
        elif isinstance(e, sp.Mul):
            z = walk(e.args[0])
            for a in e.args[1:]:
                z = z.mul(walk(a))
        elif isinstance(e, sp.Pow):
            zb, ze = walk(e.base), walk(e.exp)
            z = zb.power(ze, _exponent_magnitude(e.exp, ze))
        else:  # a function, a derivative ...: an atom over bounded arguments
            z = _Size()
            for a in e.args:
                if isinstance(a, sp.Basic):
                    w = walk(a)
                    z = _Size(max(z.digits, w.digits), max(z.degree, w.degree), 0.0)
            z = z.call(getattr(e.func, "__name__", ""), e)
        why = z.too_big()
        if why:
            raise InputError(f"{what} is too large to expand or compare: {_short(e)} has {why}")
        memo[e] = z
        return z

    return walk(expr)


def _short(e, n=60):
    try:
        text = str(e)
    except ValueError:  # an integer beyond Python's str limit
        return f"a {type(e).__name__}"
    return text if len(text) <= n else text[: n - 3] + "..."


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

    def check(node, size):
        why = size.too_big()
        if why:
            part = ast.get_source_segment(text.strip(), node) or text
            raise InputError(f"{what} = {_short(text, 80)!r} is too large to build, expand or "
                             f"compare: {_short(part, 60)} would have {why}; the bounds are "
                             "MAX_DIGITS, MAX_TERMS and MAX_DEGREE of adaptivebook.core."
                             "expressions")
        return size

    def build(node, depth=0):
        """``(sympy expression, its size bound)``; the bound is checked before building."""
        if depth > 100:
            raise _refuse(what, text, "nested too deeply")
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise _refuse(what, text, f"{v!r} is not a real number")
            if isinstance(v, float) and not np.isfinite(v):
                raise _refuse(what, text, f"{v!r} is not finite")
            if isinstance(v, int) and v.bit_length() > MAX_DIGITS * 3.33:
                check(node, _Size(v.bit_length() * math.log10(2)))
            e = sp.Integer(v) if isinstance(v, int) else sp.Float(v)
            return e, check(node, _number_size(e))
        if isinstance(node, ast.Name):
            if node.id in names:
                e = names[node.id]
                return e, bound(e, what=what) if isinstance(e, sp.Basic) else _leaf(node.id)
            if node.id in CONSTANTS:
                return CONSTANTS[node.id], _SIZE_CONSTANT
            if unknown == "symbol" and not node.id.startswith("_"):
                return sp.Symbol(node.id), _leaf(node.id)
            raise _refuse(what, text, f"{node.id!r} is not one of the names "
                                      f"{sorted(names)}")
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v, size = build(node.operand, depth + 1)
            return (-v if isinstance(node.op, ast.USub) else v), size
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            (a, za), (b, zb) = build(node.left, depth + 1), build(node.right, depth + 1)
            if isinstance(node.op, ast.Pow):
                if b.is_number and (not b.is_real or bool(abs(b) > MAX_EXPONENT)):
                    raise _refuse(what, text, f"the exponent {_short(b)} is not a real number "
                                              f"of at most {MAX_EXPONENT} in size")
                size = check(node, za.power(zb, _exponent_magnitude(b, zb)))
                if isinstance(a, sp.Abs) and b.is_integer and b.is_even:
                    e = a.args[0] ** b  # every value here is real: |a|**2k = a**2k
                    return e, check(node, bound(e, what=what))  # no longer an atom
                return a**b, size
            if isinstance(node.op, ast.Div) and b == 0:
                raise _refuse(what, text, "it divides by zero")
            size = check(node, za.add(zb) if isinstance(node.op, (ast.Add, ast.Sub))
                         else za.mul(zb))
            return _BINARY[type(node.op)](a, b), size
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            fn = FUNCTIONS.get(node.func.id)
            if fn is None:
                raise _refuse(what, text, f"{node.func.id}() is not a known function")
            if node.keywords or len(node.args) != 1:
                raise _refuse(what, text, f"{node.func.id}() takes one argument")
            v, size = build(node.args[0], depth + 1)
            e = fn(v)
            return e, check(node, size.call(node.func.id, e))
        raise _refuse(what, text, f"{type(node).__name__} is not allowed")

    return build(tree.body)[0]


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
        bound(value, what=what)
        e = _real_forms(value, what)
        if e is not value:
            bound(e, what=what)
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


def _real_forms(e, what):
    """Unevaluated derivatives done, and :math:`|a|^{2k}` as :math:`a^{2k}` (values are real)."""
    if e.has(sp.Derivative):
        for d in e.atoms(sp.Derivative):
            order = sum(int(c) if c.is_Integer else MAX_EXPONENT + 1 for _, c in d.variable_count)
            if order > MAX_EXPONENT:
                raise InputError(f"{what} contains a derivative of order {order} (at most "
                                 f"{MAX_EXPONENT})")
        e = e.replace(lambda n: isinstance(n, sp.Derivative), lambda n: n.doit())
    if e.has(sp.Abs):
        e = e.replace(lambda n: n.is_Pow and isinstance(n.base, sp.Abs) and n.exp.is_integer
                      and n.exp.is_even, lambda n: n.base.args[0] ** n.exp)
    return e


def _zero_floats(e):
    """Float zeros (``0.0``) as the exact zero, so that ``phi(0) = 0`` reads as zero."""
    if isinstance(e, sp.Float) and e.is_zero:
        return sp.Integer(0)
    if isinstance(e, sp.Basic) and e.has(sp.Float):
        return e.xreplace({f: sp.Integer(0) for f in e.atoms(sp.Float) if f.is_zero})
    return e
