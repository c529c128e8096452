"""The AST rewrite that keeps a law's (or monitor's) ``kernel_source`` vectorizable in the lane loops.

``math.exp``/``math.tanh`` become ``_vexp``/``_vtanh`` (no SVML on the benchmark CPU, and a libm
call in a lane loop blocks vectorization), ``x ** k`` with an integral exponent 0 ≤ k ≤ 16 (a
literal, or a parameter ``p[i]`` whose value is integral) becomes ``_ipowk(x)`` (repeated
multiplication), and constant-index parameter reads ``p[i]`` become locals loaded once at entry.
Anything else (``math.sin``, …) still compiles, scalar.  The source is only parsed and unparsed,
never executed here.
"""

from __future__ import annotations

import ast
from typing import Any

from designkit.simulation.kernel.templates import FASTMATH as _FASTMATH

__all__ = ["rewrite"]


class _Vectorizable(ast.NodeTransformer):
    """The three rewrites of the module docstring, collecting the powers and hoisted parameters."""

    def __init__(self, params: tuple[float, ...]):
        self.params = params
        self.powers: set[int] = set()
        self.hoisted: set[int] = set()

    def visit_Call(self, node: ast.Call) -> Any:
        """Rewrite ``math.exp``/``math.tanh`` calls in ``node`` to ``_vexp``/``_vtanh``."""
        self.generic_visit(node)
        f = node.func
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "math":
            if f.attr == "exp":
                return ast.copy_location(ast.Call(ast.Name("_vexp", ast.Load()), node.args, []), node)
            if f.attr == "tanh":
                return ast.copy_location(ast.Call(ast.Name("_vtanh", ast.Load()), node.args, []), node)
        return node

    def _int_exponent(self, e: ast.expr) -> int | None:
        val = None
        if isinstance(e, ast.Constant) and isinstance(e.value, (int, float)):
            val = float(e.value)
        elif isinstance(e, ast.Name) and e.id.startswith("_p") and e.id[2:].isdigit():
            i = int(e.id[2:])
            if 0 <= i < len(self.params):
                val = self.params[i]
        if val is not None and val == int(val) and 0 <= val <= 16:
            return int(val)
        return None

    def visit_Subscript(self, node: ast.Subscript) -> Any:
        """Rewrite a constant-index read ``p[i]`` in ``node`` to the hoisted local ``_pi``."""
        self.generic_visit(node)
        sl = node.slice
        if (
            isinstance(node.value, ast.Name)
            and node.value.id == "p"
            and isinstance(sl, ast.Constant)
            and isinstance(sl.value, int)
            and sl.value >= 0
            and isinstance(node.ctx, ast.Load)
        ):
            self.hoisted.add(node.slice.value)
            return ast.copy_location(ast.Name(f"_p{node.slice.value}", ast.Load()), node)
        return node

    def visit_BinOp(self, node: ast.BinOp) -> Any:
        """Rewrite ``x ** k`` in ``node`` (integral 0 ≤ k ≤ 16) to ``_ipowk(x)``."""
        self.generic_visit(node)
        if isinstance(node.op, ast.Pow):
            k = self._int_exponent(node.right)
            if k is not None:
                self.powers.add(k)
                return ast.copy_location(ast.Call(ast.Name(f"_ipow{k}", ast.Load()), [node.left], []), node)
        return node


def rewrite(source: str, fname: str, params: tuple[float, ...]) -> tuple[str, set[int]]:
    """The numba-ready, vectorizable source of ``fname`` in ``source`` (module docstring).

    Parameters
    ----------
    source : str
        Python source defining ``fname`` (a law's ``kernel_source`` or a monitor); only parsed.
    fname : str
        The function to rewrite (``"law_u"`` or ``"monitor"``).
    params : tuple of float
        Values of ``p``: an ``x ** p[i]`` whose value is integral becomes repeated multiplication.

    Returns
    -------
    source : str
        The rewritten source, each function decorated ``@njit(inline="always", cache=True)``.
    powers : set of int
        The exponents k whose ``_ipowk`` helpers the module must define.

    Raises
    ------
    ValueError
        If ``source`` does not define ``fname``.
    """
    tree = ast.parse(source)
    fns = [nd for nd in tree.body if isinstance(nd, ast.FunctionDef) and nd.name == fname]
    if not fns:
        raise ValueError(f"kernel source does not define {fname}(xt, yt, p)")
    tr = _Vectorizable(params)
    tree = tr.visit(tree)
    # constant-index parameter reads p[i] become locals loaded once at entry: unconditional loads
    # are hoisted out of the lane loop (inside branches they would become masked gathers)
    for nd in tree.body:
        if isinstance(nd, ast.FunctionDef) and nd.name == fname and tr.hoisted:
            pname = nd.args.args[2].arg if len(nd.args.args) > 2 else "p"
            pre = [ast.parse(f"_p{i} = {pname}[{i}]").body[0] for i in sorted(tr.hoisted)]
            nd.body = pre + nd.body
    ast.fix_missing_locations(tree)
    out = []
    for nd in tree.body:
        if isinstance(nd, (ast.Import, ast.ImportFrom)):
            continue  # math and numpy are imported by the generated module
        if isinstance(nd, ast.FunctionDef):
            nd.decorator_list = []
            out.append(f'@njit(inline="always", cache=True, fastmath={_FASTMATH})\n' + ast.unparse(nd))
        else:
            out.append(ast.unparse(nd))
    return "\n\n".join(out), tr.powers
