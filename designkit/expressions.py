"""A whitelist parser for the expression strings of user files: data, never code.

Problem files (``relations``, ``drift``, ``control_field``, ``output``, ``coordinates``), law files and
report caches carry formulas as text.  ``sympy.parse_expr`` and ``sympy.sympify`` *evaluate* their
argument as Python (``"__import__('os').system(...)"`` runs a shell command, even with restricted
``global_dict``/``local_dict``), so designkit never hands user text to them.  This module parses the
text with :func:`ast.parse` (``mode="eval"``, which only builds a syntax tree) and builds the sympy
expression itself, node by node, from a closed grammar:

* the **declared symbols** (by name) and the constants ``pi`` and ``E``;
* **numeric literals**: integers of at most ``max_integer_digits`` digits, and finite decimals, each
  turned into the nearest simple exact rational as ``sympy.nsimplify(v, rational=True)`` does
  (``0.1`` → 1/10), so that the invariance and embedding checks stay exact;
* the operators ``+``, ``-``, ``*``, ``/``, unary ``+``/``-``, parentheses, and ``**`` with an
  **integer exponent** (a literal, optionally signed) with ``|k| ≤ max_exponent``;
* the **functions** of :data:`FUNCTIONS`, called by name with exactly their number of positional
  arguments.

Everything else — attribute access, calls of other names, subscripts, lambdas, strings, bytes,
comparisons, booleans, ``None``, ``Eq``, ``Matrix``, keyword or starred arguments, f-strings, the
walrus, conditional expressions, comprehensions, complex literals, ``nan``/``oo``/``zoo``/``I`` —
is an :class:`ExpressionError` (a ``ValueError``) of one line naming the file, the key and the
offending token.  The work one string can cause is bounded before it is done: its length, the
number of nodes and the nesting depth of its tree, the exponent, the digits of every integer, the
digits of every exact number built, and (with ``polynomial=True``) the total degree
(:mod:`designkit.limits`).  A result that is not finite (``1/0``, ``log(0)``, ``nan*z1``) is an
error too.
"""

from __future__ import annotations

import ast
import math
import unicodedata
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import sympy as sp

import designkit.limits as _limits

__all__ = ["CONSTANTS", "FUNCTIONS", "ExpressionError", "as_expression", "as_expressions", "is_identifier",
           "parse_expression", "parse_number", "polynomial_degree"]

FUNCTIONS: dict[str, tuple[Callable[..., sp.Expr], int]] = {
    "sin": (sp.sin, 1), "cos": (sp.cos, 1), "tan": (sp.tan, 1),
    "asin": (sp.asin, 1), "acos": (sp.acos, 1), "atan": (sp.atan, 1), "atan2": (sp.atan2, 2),
    "sinh": (sp.sinh, 1), "cosh": (sp.cosh, 1), "tanh": (sp.tanh, 1),
    "exp": (sp.exp, 1), "log": (sp.log, 1), "sqrt": (sp.sqrt, 1),
    "Abs": (sp.Abs, 1), "abs": (sp.Abs, 1), "sign": (sp.sign, 1),
}
"""The functions an expression may call: name → (sympy function, number of arguments)."""

CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi, "E": sp.E}
"""The named constants an expression may use."""

_RESERVED = set(FUNCTIONS) | set(CONSTANTS) | {"I", "oo", "zoo", "nan", "True", "False", "None"}

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_FORBIDDEN_NODES: dict[type, str] = {
    ast.Attribute: "attribute access is", ast.Subscript: "subscripts are", ast.Lambda: "lambdas are",
    ast.Compare: "comparisons are", ast.BoolOp: "boolean operators are",
    ast.IfExp: "conditional expressions are", ast.NamedExpr: "the walrus operator is",
    ast.JoinedStr: "f-strings are", ast.FormattedValue: "f-strings are",
    ast.Starred: "starred arguments are", ast.List: "lists are", ast.Tuple: "tuples are",
    ast.Set: "sets are", ast.Dict: "dicts are", ast.ListComp: "comprehensions are",
    ast.SetComp: "comprehensions are", ast.DictComp: "comprehensions are",
    ast.GeneratorExp: "comprehensions are", ast.Await: "await is", ast.Yield: "yield is",
    ast.YieldFrom: "yield is", ast.Slice: "slices are",
}


class ExpressionError(ValueError):
    """An expression string outside the whitelist grammar of :mod:`designkit.expressions`."""


def _short(text: str, n: int = 60) -> str:
    text = text.replace("\n", "\\n")
    return text if len(text) <= n else text[: n - 12] + "…" + text[-11:]


def is_identifier(name: Any) -> bool:
    """Whether ``name`` can name a coordinate, state or input in an expression.

    Parameters
    ----------
    name : Any
        The candidate name.

    Returns
    -------
    bool
        True for an ASCII Python identifier (``[A-Za-z_][A-Za-z0-9_]*``, at most 64 characters) that
        is not a keyword, not a function or constant of the grammar and not one of ``I``, ``oo``,
        ``zoo``, ``nan``.
    """
    import keyword

    return (isinstance(name, str) and 0 < len(name) <= 64 and name.isascii() and name.isidentifier()
            and not keyword.iskeyword(name) and name not in _RESERVED)


def polynomial_degree(expr: sp.Expr, symbols: Iterable[sp.Symbol]) -> int:
    """Total degree of the polynomial ``expr`` in ``symbols`` (0 for a constant).

    Parameters
    ----------
    expr : sympy.Expr
        A polynomial in ``symbols`` with constant coefficients.
    symbols : iterable of sympy.Symbol
        The variables.

    Returns
    -------
    int
        max over the monomials z^β of |β| = β₁ + … + βₙ.

    Raises
    ------
    ExpressionError
        When ``expr`` is not a polynomial in ``symbols``.
    """
    syms = tuple(symbols)
    try:
        return int(sp.Poly(expr, *syms).total_degree()) if syms else 0
    except (sp.PolynomialError, sp.GeneratorsNeeded):
        raise ExpressionError(f"{_short(str(expr))} is not a polynomial in "
                              f"{[str(s) for s in syms]}") from None


def parse_number(value: Any, where: str = "number") -> sp.Rational:
    """An exact rational from a JSON/TOML number (not from text), with the size limits.

    Parameters
    ----------
    value : int or float
        The number; booleans, strings and non-finite floats are refused.
    where : str
        File and key, for the message.

    Returns
    -------
    sympy.Rational
        ``Integer(value)`` for an int; ``nsimplify(value, rational=True)`` for a float.

    Raises
    ------
    ExpressionError
        For a non-number, a non-finite float, or more than ``max_integer_digits`` digits.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ExpressionError(f"{where}: must be a number; got {type(value).__name__} {_short(repr(value))}")
    return _literal(value, where, repr(value))


def _literal(value: int | float, where: str, token: str) -> sp.Rational:
    lim = _limits.LIMITS
    if isinstance(value, int):
        if value != 0 and math.log10(abs(value)) >= lim.max_integer_digits:
            raise ExpressionError(f"{where}: the integer {_short(token)} has more than "
                                  f"{lim.max_integer_digits} digits (limit max_integer_digits)")
        return sp.Integer(value)
    if not math.isfinite(value):
        raise ExpressionError(f"{where}: the number {_short(token)} is not finite")
    if value != 0 and not (-lim.max_integer_digits < math.log10(abs(value)) < lim.max_integer_digits):
        raise ExpressionError(f"{where}: the number {_short(token)} is outside 1e±{lim.max_integer_digits} "
                              f"(limit max_integer_digits)")
    r = sp.nsimplify(value, rational=True)
    return sp.Rational(r)


def parse_expression(
    text: Any,
    symbols: Mapping[str, sp.Symbol] | Iterable[sp.Symbol] | None,
    *,
    where: str = "expression",
    polynomial: bool = False,
    functions: bool = True,
) -> sp.Expr:
    """Parse ``text`` into a sympy expression by the whitelist grammar of the module doc.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"z1 - z2**2 - z3**2"`` or ``"sin(theta)"``.
    symbols : mapping name → sympy.Symbol, iterable of sympy.Symbol, or None
        The declared names; a name that is neither declared nor in :data:`CONSTANTS` or
        :data:`FUNCTIONS` is an error.  None: every identifier (:func:`is_identifier`) becomes a
        real symbol of that name (for display only, e.g. a formula printed in a report).
    where : str
        The file and key of the text (``"p.toml: [system]: relations[0]"``), prefixed to every
        message.
    polynomial : bool
        Require a polynomial in the symbols with constant coefficients: no functions, no division by
        an expression in the symbols, no negative powers of one, total degree ≤ ``max_degree``.
    functions : bool
        Allow the calls of :data:`FUNCTIONS` (ignored, i.e. False, when ``polynomial``).

    Returns
    -------
    sympy.Expr
        The expression, with exact rational coefficients.

    Raises
    ------
    ExpressionError
        One line ``"<where>: ...: '<token>'"`` for anything outside the grammar or a limit.

    Examples
    --------
    Decimals become exact rationals; a call outside the whitelist is refused before anything runs:

    >>> import sympy as sp
    >>> from designkit.expressions import parse_expression
    >>> z1, z2, z3 = sp.symbols("z1 z2 z3")
    >>> parse_expression("z1 - z2**2 - 0.5*z3", [z1, z2, z3], polynomial=True)
    z1 - z2**2 - z3/2
    >>> parse_expression("__import__('os').system('true')", [z1], where="p.toml: relations[0]")
    Traceback (most recent call last):
    ...
    designkit.expressions.ExpressionError: p.toml: relations[0]: only calls of the functions ...
    """
    free = symbols is None
    names = {} if free else dict(symbols) if isinstance(symbols, Mapping) else {str(s): s for s in symbols}
    names = {unicodedata.normalize("NFKC", k): v for k, v in names.items()}
    lim = _limits.LIMITS
    if not isinstance(text, str):
        raise ExpressionError(f"{where}: must be a string; got {type(text).__name__} {_short(repr(text))}")
    if len(text) > lim.max_expression_length:
        raise ExpressionError(f"{where}: the expression has {len(text)} characters, above the limit "
                              f"max_expression_length = {lim.max_expression_length}")
    if not text.strip():
        raise ExpressionError(f"{where}: the expression is empty")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        hint = " (use ** for powers)" if "^" in text else ""
        raise ExpressionError(f"{where}: {_short(text)!r} is not a valid sympy expression: "
                              f"{exc.msg}{hint}") from None
    except (ValueError, RecursionError, MemoryError) as exc:  # null bytes; nesting the parser refuses
        raise ExpressionError(f"{where}: {_short(text)!r} cannot be parsed: {type(exc).__name__}") from None
    # bound the tree before building anything (iteratively: no recursion on hostile depth)
    count, stack = 0, [(tree.body, 1)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > lim.max_expression_nodes:
            raise ExpressionError(f"{where}: the expression has more than {lim.max_expression_nodes} "
                                  f"syntax nodes (limit max_expression_nodes)")
        if depth > lim.max_expression_depth:
            raise ExpressionError(f"{where}: the expression is nested deeper than "
                                  f"{lim.max_expression_depth} (limit max_expression_depth)")
        stack.extend((c, depth + 1) for c in ast.iter_child_nodes(node))
    deg = _degree_bound(tree.body)
    if deg > lim.max_degree:
        raise ExpressionError(f"{where}: {_short(text)!r} has degree up to {deg}, above the limit "
                              f"max_degree = {lim.max_degree}")
    if free:
        for node in ast.walk(tree):
            if isinstance(node, ast.Name) and is_identifier(node.id) and node.id not in names:
                names[node.id] = sp.Symbol(node.id, real=True)
        called = {n.func.id for n in ast.walk(tree)
                  if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
        names = {k: v for k, v in names.items() if k not in called}
    b = _Builder(text.strip(), names, where, polynomial, functions and not polynomial)
    expr = b.build(tree.body)
    if expr.has(sp.nan, sp.zoo, sp.oo, -sp.oo):
        raise ExpressionError(f"{where}: {_short(text)!r} is not finite (it evaluates to "
                              f"{_short(str(expr))})")
    if polynomial:
        deg = polynomial_degree(expr, tuple(names.values()))
        if deg > lim.max_degree:
            raise ExpressionError(f"{where}: the polynomial has degree {deg}, above the limit "
                                  f"max_degree = {lim.max_degree}")
    return expr


def _degree_bound(node: ast.AST) -> int:
    """An upper bound of the total degree the tree can have once expanded (depth already bounded).

    A name counts 1, a number 0; ``+``/``-`` take the maximum, ``*``/``/`` the sum, ``**k`` multiplies
    by |k|, a function call counts as its arguments' degree (so ``sin(z1)**40`` is degree 40 too).
    """
    if isinstance(node, ast.Name):
        return 1
    if isinstance(node, ast.UnaryOp):
        return _degree_bound(node.operand)
    if isinstance(node, ast.BinOp):
        if isinstance(node.op, ast.Pow):
            e = node.right
            while isinstance(e, ast.UnaryOp):
                e = e.operand
            k = e.value if isinstance(e, ast.Constant) and isinstance(e.value, int) else 1
            return _degree_bound(node.left) * min(abs(int(k)), 10**6)
        if isinstance(node.op, ast.Add | ast.Sub):
            return max(_degree_bound(node.left), _degree_bound(node.right))
        return _degree_bound(node.left) + _degree_bound(node.right)
    if isinstance(node, ast.Call):
        return max((_degree_bound(a) for a in node.args), default=0)
    return 0


def as_expression(
    value: Any,
    symbols: Mapping[str, sp.Symbol] | Iterable[sp.Symbol] | None,
    *,
    where: str = "expression",
    polynomial: bool = False,
) -> sp.Expr:
    """An API argument as a sympy expression: never ``sympify`` on user text.

    Parameters
    ----------
    value : sympy.Expr, str, int or float
        A sympy expression is taken as it is (it is already an object, not text); a string is
        parsed by :func:`parse_expression`; a number becomes an exact rational
        (:func:`parse_number`).  Anything else (booleans, relations such as ``Eq``, ``True``,
        matrices, ``None``) is refused.
    symbols : mapping name → sympy.Symbol, iterable of sympy.Symbol, or None
        The names a string may use and the symbols an expression may contain (None: any
        identifier, see :func:`parse_expression`).
    where : str
        Where the value comes from, prefixed to messages.
    polynomial : bool
        Require a polynomial in ``symbols`` of degree ≤ ``max_degree``.

    Returns
    -------
    sympy.Expr
        The expression (finite: no ``nan``, ``zoo``, ``oo``).

    Raises
    ------
    ExpressionError
        One line naming ``where``.
    """
    if isinstance(value, str):
        return parse_expression(value, symbols, where=where, polynomial=polynomial)
    names = {} if symbols is None else dict(symbols) if isinstance(symbols, Mapping) else {
        str(s): s for s in symbols}
    if isinstance(value, bool) or (isinstance(value, sp.logic.boolalg.Boolean)
                                   and not isinstance(value, sp.Expr)):  # True, Eq(...), z1 > 0
        raise ExpressionError(f"{where}: a relation or boolean is not an expression; got "
                              f"{_short(str(value))!r}")
    if isinstance(value, int | float):
        return parse_number(value, where)
    if not isinstance(value, sp.Expr):
        raise ExpressionError(f"{where}: must be a sympy expression or a string; got {type(value).__name__}")
    if value.has(sp.nan, sp.zoo, sp.oo, -sp.oo):
        raise ExpressionError(f"{where}: {_short(str(value))!r} is not finite")
    extra = set() if symbols is None else value.free_symbols - set(names.values())
    if extra:
        raise ExpressionError(f"{where}: uses symbols {sorted(map(str, extra))} that are not states or "
                              f"coordinates {sorted(names)[:12]}")
    if polynomial:
        deg = polynomial_degree(value, tuple(names.values()) if names else tuple(value.free_symbols))
        if deg > _limits.LIMITS.max_degree:
            raise ExpressionError(f"{where}: the polynomial has degree {deg}, above the limit "
                                  f"max_degree = {_limits.LIMITS.max_degree}")
    return value


def as_expressions(values: Any, symbols: Mapping[str, sp.Symbol] | Iterable[sp.Symbol], *, where: str,
                   polynomial: bool = False) -> list[sp.Expr]:
    """:func:`as_expression` for each entry of a vector (a list, tuple or sympy column/row matrix).

    Parameters
    ----------
    values : sequence or sympy.MatrixBase
        The entries.
    symbols : mapping name → sympy.Symbol, or iterable of sympy.Symbol
        As for :func:`as_expression`.
    where : str
        Where the vector comes from; entries are named ``where[i]``.
    polynomial : bool
        As for :func:`as_expression`.

    Returns
    -------
    list of sympy.Expr

    Raises
    ------
    ExpressionError
        For a value that is not a vector or for any bad entry.
    """
    if isinstance(values, sp.MatrixBase):
        if 1 not in values.shape:
            raise ExpressionError(f"{where}: must be a vector; got shape {values.shape}")
        items = list(values)
    elif isinstance(values, list | tuple):
        items = list(values)
    else:
        raise ExpressionError(f"{where}: must be a list of expressions; got {type(values).__name__}")
    syms = dict(symbols) if isinstance(symbols, Mapping) else {str(s): s for s in symbols}
    return [as_expression(v, syms, where=f"{where}[{i}]", polynomial=polynomial) for i, v in enumerate(items)]


class _Builder:
    """Build the sympy expression of an already bounded syntax tree."""

    def __init__(self, text: str, names: dict[str, sp.Symbol], where: str, polynomial: bool,
                 functions: bool) -> None:
        self.text, self.names, self.where = text, names, where
        self.polynomial, self.functions = polynomial, functions
        self.syms = set(names.values())

    def fail(self, node: ast.AST, reason: str) -> ExpressionError:
        seg = ast.get_source_segment(self.text, node) or type(node).__name__
        return ExpressionError(f"{self.where}: {reason}: {_short(seg)!r}")

    def build(self, node: ast.AST) -> sp.Expr:
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or v is None or not isinstance(v, int | float):
                kind = {str: "strings", bytes: "bytes", complex: "complex numbers"}.get(
                    type(v), "booleans" if isinstance(v, bool) else "None" if v is None else "this constant")
                raise self.fail(node, f"{kind} {'is' if v is None else 'are'} not allowed")
            seg = ast.get_source_segment(self.text, node) or repr(v)
            return _literal(v, self.where, seg)
        if isinstance(node, ast.Name):
            name = node.id
            if name in self.names:
                return self.names[name]
            if name in CONSTANTS and not self.polynomial:
                return CONSTANTS[name]
            known = sorted(self.names) + ([] if self.polynomial else sorted(CONSTANTS))
            raise self.fail(node, f"uses unknown names [{name!r}] (known: {', '.join(known)[:200]})")
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -self.build(node.operand)
            if isinstance(node.op, ast.UAdd):
                return self.build(node.operand)
            raise self.fail(node, "this operator is not allowed (only + - * / ** and unary ±)")
        if isinstance(node, ast.BinOp):
            op = _BINOPS.get(type(node.op))
            if op is None:
                hint = " (use ** for powers)" if isinstance(node.op, ast.BitXor) else ""
                raise self.fail(node, f"this operator is not allowed (only + - * / ** and unary ±){hint}")
            if op == "**":
                return self.power(node)
            left, right = self.build(node.left), self.build(node.right)
            if op == "+":
                return left + right
            if op == "-":
                return left - right
            if op == "*":
                self.check_digits(node, left, right, 1)
                return left * right
            if right == 0:
                raise self.fail(node, "division by zero")
            if self.polynomial and right.free_symbols:
                raise self.fail(node, "a polynomial is required here: division by an expression in "
                                      "the variables")
            self.check_digits(node, left, right, 1)
            return left / right
        if isinstance(node, ast.Call):
            return self.call(node)
        what = _FORBIDDEN_NODES.get(type(node), f"{type(node).__name__} is")
        raise self.fail(node, f"{what} not allowed")

    def power(self, node: ast.BinOp) -> sp.Expr:
        e = node.right
        sign = 1
        while isinstance(e, ast.UnaryOp) and isinstance(e.op, ast.USub | ast.UAdd):
            sign = -sign if isinstance(e.op, ast.USub) else sign
            e = e.operand
        if not (isinstance(e, ast.Constant) and isinstance(e.value, int) and not isinstance(e.value, bool)):
            raise self.fail(node.right, "the exponent must be an integer literal (use sqrt(...) for roots)")
        k = sign * e.value
        lim = _limits.LIMITS
        if abs(k) > lim.max_exponent:
            raise self.fail(node.right, f"the exponent is above the limit max_exponent = {lim.max_exponent}")
        base = self.build(node.left)
        if k < 0 and base == 0:
            raise self.fail(node, "division by zero")
        if k < 0 and self.polynomial and base.free_symbols:
            raise self.fail(node, "a polynomial is required here: negative power of an expression in "
                                  "the variables")
        self.check_digits(node, base, sp.Integer(1), abs(k))
        return base ** k

    def check_digits(self, node: ast.AST, a: sp.Expr, b: sp.Expr, k: int) -> None:
        """Refuse to build an exact number with more than ``max_number_digits`` digits."""
        def digits(x: sp.Expr) -> int:
            if isinstance(x, sp.Rational):
                return len(str(abs(x.p))) + len(str(x.q))
            nums = [t for t in x.atoms(sp.Rational)]
            return max((len(str(abs(t.p))) + len(str(t.q)) for t in nums), default=1)
        est = k * digits(a) + digits(b)
        if est > _limits.LIMITS.max_number_digits:
            raise self.fail(node, f"this builds a number of about {est} digits, above the limit "
                                  f"max_number_digits = {_limits.LIMITS.max_number_digits}")

    def call(self, node: ast.Call) -> sp.Expr:
        if not isinstance(node.func, ast.Name):
            raise self.fail(node.func, "only calls of the functions "
                                       f"{', '.join(sorted(FUNCTIONS))} by name are allowed")
        name = node.func.id
        if name not in FUNCTIONS or name in self.names:
            raise self.fail(node.func, f"unknown function (allowed: {', '.join(sorted(FUNCTIONS))})")
        if not self.functions:
            raise self.fail(node, "a polynomial is required here: no function calls")
        if node.keywords:
            raise self.fail(node, "keyword arguments are not allowed")
        fn, arity = FUNCTIONS[name]
        if any(isinstance(a, ast.Starred) for a in node.args):
            raise self.fail(node, "starred arguments are not allowed")
        if len(node.args) != arity:
            raise self.fail(node, f"{name} takes {arity} argument{'s' if arity > 1 else ''}; "
                                  f"got {len(node.args)}")
        args = [self.build(a) for a in node.args]
        try:
            return fn(*args)
        except (TypeError, ValueError, ArithmeticError) as exc:
            raise self.fail(node, f"cannot evaluate ({type(exc).__name__})") from None
