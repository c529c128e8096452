"""The compiled fast path: a numba Dormand–Prince pair (DOP853 or DOPRI5) over SIMD lanes of
trajectories, generated per loop and per method.

For one closed loop (system matrices, gain structure, law, monitor) this module writes the
Python source of a numba module and imports it from an on-disk cache directory
(``$DESIGNKIT_CACHE_DIR`` or ``~/.cache/designkit/simkernels``), so numba's ``cache=True`` keeps the
machine code across runs; the file name is a hash of the source.

Design (measured on the 2-core AVX-512 class machine of ``notes/simulation-anchors.md``):

* Trajectories run in blocks of up to ``LANES = 32`` lanes; every lane has its own t, h, error
  history and events, and the innermost loops run over lanes so LLVM vectorizes them.  A lane
  whose trajectory finished is refilled with the next trajectory of its chunk, so one slow
  trajectory does not idle the block; chunks are pulled by worker threads (the kernel releases the GIL;
  plain threads compile much faster than numba's ``parallel=True``).
* The right-hand side is generated with the nonzero entries of A, B, b, C as literals; the gain
  K = K₀ + α K₁ is a runtime input, so one kernel serves every α and every fixed K.
* The law's ``kernel_source`` is inlined after an AST rewrite that keeps it vectorizable:
  ``math.exp``/``math.tanh`` become :func:`_vexp`/:func:`_vtanh` below (no SVML on this CPU, and a
  libm call in a lane loop blocks vectorization) and ``x ** p[i]`` with an integral parameter
  becomes repeated multiplication.  Anything else (``math.sin``, …) still compiles, scalar.
* The step-size controller's exponents are dyadic (DOPRI5 11/64 and 5/128, DOP853 15/128 and
  5/128) so that err^{expo} is a product of nested square roots (vectorizable); see
  :mod:`designkit.simulation.numpy_path` and :class:`~designkit.simulation.tableau.RungeKuttaPair`.
* DOP853 (12 stages + FSAL, 16 rows of k per lane block) measured ≈ 113–120 ns per lane-step
  against DOPRI5's ≈ 63–68 ns, and 3.4× fewer steps at the same final accuracy where accuracy
  bounds the step (α = 0.5 and 3): ≈ 1.9× the throughput.  Its 7th-order dense output needs three
  more stages; they are evaluated per lane, scalar (``_rhs1``), only on steps with a sample or an
  event.  Each method is its own generated module (DOP853 compiles in ≈ 15–20 s cold, DOPRI5 ≈ 9 s).
* All per-block data sit in one flat array ``W`` in rows of ``LANES`` doubles at compile-time
  offsets; each stage is one generated lane loop (stage sum fused with the vector field, k_s
  written in place); law parameters ``p[i]`` are read once before the loop (inside a branch they
  became masked gathers); the per-lane metrics are inlined as plain products (a tuple-returning
  helper and ``** 2`` kept LLVM from vectorizing the step-control loop).  Measured ≈ 52 ns CPU per
  lane-step (one DOPRI5 step of one trajectory, six right-hand sides) per thread.
* The law's tanh is ≈ a quarter of that (≈ 38 ns per lane-step with a rational stand-in) and
  latency-bound: Estrin's scheme for P₁₆ (depth 5 instead of Horner's 16) measured ≈ 52 → 49 ns
  but +1.2 s of numba compile per kernel, so it is not used (cold test budget).  Dividing less
  (1/a + 1/b as one quotient) measured no gain, nor did 16 or 64 lanes.  Two threads scale
  1.6–1.8×, as a pure-compute numba loop on this 2-vCPU machine does.
* Stiffness (the transition band of smooth laws, the observer mode ≈ −α): the PI controller keeps
  h at the stability boundary without oscillating; h|λ| is estimated on each accepted step
  (Hairer's test) and the count of stiff steps is reported per trajectory (``n_stiff``); where
  that bounds the step (large α), ``method='auto'`` takes DOPRI5 (``engine.choose_method``).

_vexp(x) = P₁₆(x/2¹⁰)^{2¹⁰} with P₁₆ the degree-16 Taylor polynomial (truncation < 5e−18 relative
for |x| ≤ 709), relative error ≲ 3e−13 after the squarings (rounding doubles at each squaring);
_vtanh(x) = (e − 1)/(e + 1) with e = P₁₆(2x/2⁶)^{2⁶} and x clipped to [−20, 20]
(|tanh(20) − 1| < 1e−17); absolute error ≲ 1e−14 (tests).
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import math
import os
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from designkit.simulation import tableau as tb
from designkit.simulation.numpy_path import FACOLD_MIN, SAFE
from designkit.simulation.spec import LoopSpec, Options

__all__ = ["integrate_compiled", "kernel_source_for", "compile_kernel", "cache_dir", "n_threads", "LANES"]

LANES = 32
_FASTMATH = "{'contract'}"

# rows of the per-lane state table st (NV, L)
_ROWS = [
    "T",
    "H",
    "TB",
    "AL",
    "ACT",
    "FOB",
    "LREJ",
    "NACC",
    "NREJ",
    "NSTIFF",
    "NSIGN",
    "SLAST",
    "MAXEPS",
    "MAXMON",
    "TTT",
    "TRAJ",
    "NIDX",
    "NEXTJ",
    "TNEXT",
    "OK",
    "FLAG",
    "TOLD",
    "HOLD",
    "REFRESH",
    "ACC",
    "STN",
    "STD",
    "ACC3",
]
# columns of the per-trajectory float output table
_OUT = ["T_END", "STATUS", "TTT", "MAXEPS", "MAXMON", "NACC", "NREJ", "NSTIFF", "NSIGN"]

_LOADED: dict[str, Any] = {}  # in-process memo of imported kernel modules (by source hash)
_BY_STRUCTURE: dict[tuple, Any] = {}


def cache_dir() -> Path:
    """Directory of the generated kernel modules (numba caches their machine code next to them)."""
    env = os.environ.get("DESIGNKIT_CACHE_DIR")
    if env:
        base = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "designkit"
    d = base / "simkernels"
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / ".probe"
        probe.touch()
        return d
    except OSError:
        d = Path(tempfile.gettempdir()) / "designkit-simkernels"
        d.mkdir(parents=True, exist_ok=True)
        return d


# ---------------------------------------------------------------------------------------------
# law rewriting
# ---------------------------------------------------------------------------------------------


class _Vectorizable(ast.NodeTransformer):
    def __init__(self, params: tuple[float, ...]):
        self.params = params
        self.powers: set[int] = set()
        self.hoisted: set[int] = set()

    def visit_Call(self, node: ast.Call) -> Any:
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
        self.generic_visit(node)
        if isinstance(node.op, ast.Pow):
            k = self._int_exponent(node.right)
            if k is not None:
                self.powers.add(k)
                return ast.copy_location(ast.Call(ast.Name(f"_ipow{k}", ast.Load()), [node.left], []), node)
        return node


def _rewrite(source: str, fname: str, params: tuple[float, ...]) -> tuple[str, set[int]]:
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


# ---------------------------------------------------------------------------------------------
# source generation
# ---------------------------------------------------------------------------------------------


def _lin(coefs: np.ndarray, names: list[str]) -> str:
    parts = []
    for c, nm in zip(coefs, names, strict=True):
        c = float(c)
        if c == 0.0:
            continue
        if c == 1.0:
            parts.append(f"+ {nm}")
        elif c == -1.0:
            parts.append(f"- {nm}")
        else:
            parts.append(f"+ {c!r} * {nm}")
    return " ".join(parts)


def _expr(*pieces: str) -> str:
    s = " ".join(p for p in pieces if p).strip()
    if not s:
        return "0.0"
    if s.startswith("+ "):
        s = s[2:]
    return s


_HELPERS = """
@njit(inline="always", cache=True, fastmath=FM)
def _poly16(y):
    return 1.0 + y * (1.0 + y * (C2 + y * (C3 + y * (C4 + y * (C5 + y * (C6 + y * (C7 + y * (C8
        + y * (C9 + y * (C10 + y * (C11 + y * (C12 + y * (C13 + y * (C14 + y * (C15 + y * C16)))))))))))))))


@njit(inline="always", cache=True, fastmath=FM)
def _vexp(x):
    x = min(max(x, -708.0), 709.0)
    r = _poly16(x * 0.0009765625)
    for _ in range(10):
        r = r * r
    return r


@njit(inline="always", cache=True, fastmath=FM)
def _vtanh(x):
    x = min(max(x, -20.0), 20.0)
    e = _poly16(x * 0.03125)
    for _ in range(6):
        e = e * e
    return (e - 1.0) / (e + 1.0)


@njit(cache=True)
def _mix(x):
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@njit(cache=True)
def _gauss(seed, traj, idx, comp):
    key = ((np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15))
           ^ (np.uint64(traj) * np.uint64(0xD1B54A32D192ED03))
           ^ (np.uint64(idx) * np.uint64(0x8CB92BA72F3D8DD7))
           ^ (np.uint64(comp) * np.uint64(0xF1357AEA2E62A9C5)))
    a = _mix(key)
    b = _mix(a ^ np.uint64(0x9E3779B97F4A7C15))
    u1 = (float(a >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)
    u2 = float(b >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
"""


def kernel_source_for(spec: LoopSpec, monitor_src: str | None = None, method: str = "dopri5") -> str:
    """The Python source of the numba module integrating ``spec`` (see the module docstring).

    All per-block data live in one flat work array ``W`` with rows of ``LANES`` doubles at
    compile-time constant offsets, so that LLVM's dependence analysis sees constant distances
    between the rows it loads and stores and vectorizes the lane loops without runtime checks.
    """
    law = spec.law
    if law.kernel_source is None:
        raise ValueError(f"law {law.name!r} has no kernel_source")
    law_src, powers = _rewrite(law.kernel_source, "law_u", law.kernel_params)
    if monitor_src is not None:
        mon_src, p2 = _rewrite(monitor_src, "monitor", ())
        powers |= p2
        has_mon = True
    else:
        mon_src = (
            f'@njit(inline="always", cache=True, fastmath={_FASTMATH})\n'
            "def monitor(xt, yt, p):\n    return 0.0"
        )
        has_mon = False
    M = tb.METHODS[method]
    S = M.s
    n, p, ns = spec.n, spec.p, spec.ns
    coupled = spec.mode == "coupled"
    nc = spec.n_controlled
    li0, li1 = spec.law_indices
    LN = LANES
    # rows: y, y_new (stage s+1 argument), the c = 1 stage's argument, k_1..k_s, k_{s+1} = KT
    OY, OS, OS6 = 0, ns * LN, 2 * ns * LN
    OK = [(3 + j) * ns * LN for j in range(S + 1)]  # k_{s+1} lives in the RHS output rows KT
    OKT = OK[S]
    OST = (4 + S) * ns * LN
    ONZ = OST + len(_ROWS) * LN
    NW = ONZ + p * LN

    def y(i: int) -> str:
        return f"W[{OY + i * LN} + l]"

    def sS(i: int) -> str:
        return f"W[{OS + i * LN} + l]"

    def s6(i: int) -> str:
        return f"W[{OS6 + i * LN} + l]"

    def k(j: int, i: int) -> str:
        return f"W[{OK[j] + i * LN} + l]"

    L = [
        f"# generated by designkit.simulation.kernel for {spec.problem.name!r} / {law.name!r} "
        f"/ mode {spec.mode} / {M.name}",
        "import math",
        "import numpy as np",
        "from numba import njit",
        "",
    ]
    L.append(f"FM = {_FASTMATH}")
    for kk in range(2, 17):
        L.append(f"C{kk} = {1.0 / math.factorial(kk)!r}")
    for i, r in enumerate(_ROWS):
        L.append(f"R_{r} = {OST + i * LN}")
    for i, r in enumerate(_OUT):
        L.append(f"O_{r} = {i}")
    L.append(f"LANES = {LN}\nNS = {ns}\nNP = {p}\nNW = {NW}\nOY = {OY}\nOS = {OS}\nOKT = {OKT}\nONZ = {ONZ}")
    L.append(f"OK1 = {OK[0]}")
    L.append(f"NN = {n}\nCOUPLED = {coupled!r}\nLI0 = {li0}\nLI1 = {li1}")
    if M.name == "dopri5":  # the dense output's coefficients (see _DENSE)
        L.append(f"PT = np.array({tb.P.tolist()!r})")
    else:
        L.append(f"AX = np.array({tb.DOP853_A.tolist()!r})")
        L.append(f"DX = np.array({tb.DOP853_D.tolist()!r})")
    L.append(f"OKS = np.array({OK!r}, dtype=np.int64)")
    L.append(_HELPERS.replace("@njit(", "@njit(error_model='numpy', "))
    for kk in sorted(powers):
        body = " * ".join(["x"] * kk) if kk > 0 else "1.0"
        L.append(f'@njit(inline="always", cache=True)\ndef _ipow{kk}(x):\n    return {body}\n')
    L.append(law_src.replace("@njit(", "@njit(error_model='numpy', ") + "\n")
    L.append(mon_src.replace("@njit(", "@njit(error_model='numpy', ") + "\n")

    # ---- right-hand side over lanes: rows S -> rows KT
    v = [f"v{i}" for i in range(ns)]
    zn = v[:n]

    def bu(row: np.ndarray, names: list[str]) -> str:
        return _lin(row, names).replace("+ ", "+ u * ").replace("- ", "- u * ")

    def rhs_function(
        name: str, loads: list[str], out_off: int, extra: list[tuple[int, int]], scalar: bool = False
    ) -> str:
        """Source of a lane loop: v_i = loads[i], then the vector field of v into the rows at
        ``out_off``; ``extra`` = [(row offset, number of states)] also receive v.  With ``scalar``
        the same field for the one lane ``l``, from the vector ``yin`` into the vector ``out``
        (the extra stages of a dense output)."""
        if scalar:
            sig = f"def {name}(W, l, yin, out, lp, kp):"
        else:
            sig = f"def {name}(W, lp, kp, nl):"
        g = ["@njit(cache=True, error_model='numpy', fastmath=FM)", sig]
        if coupled:  # gain entries K = K0 + a K1 are runtime values (one kernel for every α and K)
            for i in range(n):
                for kq in range(p):
                    g.append(f"    k0_{i}_{kq} = kp[{i * p + kq}]")
                    g.append(f"    k1_{i}_{kq} = kp[{n * p + i * p + kq}]")
        ind = "    " if scalar else "        "
        if not scalar:
            g.append("    for l in range(nl):")
            g.append("        hl = W[R_H + l]")

        def out(i: int) -> str:
            return f"out[{i}]" if scalar else f"W[{out_off + i * LN} + l]"

        for i in range(ns):
            g.append(f"{ind}v{i} = {loads[i]}")
        for off, cnt in extra:
            for i in range(cnt):
                g.append(f"{ind}W[{off + i * LN} + l] = v{i}")
        g.append(f"{ind}u = law_u(v{li0}, v{li1}, lp)")
        for i in range(n):
            g.append(
                f"{ind}{out(i)} = "
                + _expr(_lin(spec.A[i], zn), bu(spec.B[i], zn), _lin([spec.b[i]], ["1.0"]))
            )
        if coupled:
            zh = v[n : 2 * n]
            g.append(f"{ind}a = W[R_AL + l]")
            for kq in range(p):
                diff = [f"({zh[j]} - {zn[j]})" for j in range(n)]
                g.append(f"{ind}q{kq} = " + _expr(_lin(spec.C[kq], diff), f"- W[{ONZ + kq * LN} + l]"))
            for i in range(n):
                kt = [f"- (k0_{i}_{kq} + k1_{i}_{kq} * a) * q{kq}" for kq in range(p)]
                g.append(
                    f"{ind}{out(n + i)} = "
                    + _expr(_lin(spec.A[i], zh), bu(spec.B[i], zh), _lin([spec.b[i]], ["1.0"]), " ".join(kt))
                )
        g.append(f"{ind}{out(ns - 1)} = u")
        return "\n".join(g) + "\n"

    def scalar_rhs_function() -> str:
        return rhs_function("_rhs1", [f"yin[{i}]" for i in range(ns)], 0, [], scalar=True)

    # f at the rows S into the rows KT (refresh of k1 after a refill or a new noise sample)
    L.append(rhs_function("_rhs", [sS(i) for i in range(ns)], OKT, []))
    # stages 2..7, each fused with its stage sum v = y + h Σ_j a_sj k_j and writing k_s directly;
    # only y₆ (stiffness estimate, controlled states) and y₇ = y_new (error, acceptance) are stored
    for st_i in range(1, S + 1):
        loads = []
        for i in range(ns):
            terms = " + ".join(f"{M.A[st_i, j]!r} * {k(j, i)}" for j in range(st_i) if M.A[st_i, j] != 0.0)
            loads.append(f"{y(i)} + hl * ({terms})")
        extra = [(OS6, nc)] if st_i == S - 1 else ([(OS, ns)] if st_i == S else [])
        L.append(rhs_function(f"_stage{st_i + 1}", loads, OK[st_i], extra))
    L.append(scalar_rhs_function())
    L.append(_DENSE[M.name])
    L.append(_HINIT.replace("ORD_", repr(float(M.order))).replace("NC_", str(nc)))

    # ---- per-lane metrics (‖ε‖, distance to the target, max |z|, |ẑ|) of the state in rows `off`;
    # emitted inline as plain products (an inlined helper returning a tuple, or ``** 2``, kept LLVM
    # from vectorizing the control loop)
    def metric_lines(off: int, ind: str) -> list[str]:
        out = []
        if coupled:
            for i in range(n):
                out.append(f"{ind}de{i} = W[{off + (n + i) * LN} + l] - W[{off + i * LN} + l]")
            out.append(f"{ind}epsn = math.sqrt(" + " + ".join(f"de{i} * de{i}" for i in range(n)) + ")")
        else:
            out.append(f"{ind}epsn = 0.0")
        out.append(f"{ind}dx0 = W[{off + li0 * LN} + l] - tgx")
        out.append(f"{ind}dx1 = W[{off + li1 * LN} + l] - tgy")
        out.append(f"{ind}dist = math.sqrt(dx0 * dx0 + dx1 * dx1)")
        out.append(f"{ind}am = " + _nested_max([f"abs(W[{off + i * LN} + l])" for i in range(nc)]))
        return out

    # ---- stages 2..7: the fused functions above
    stage_code = "\n".join(f"            _stage{st_i}(W, lp, kp, nl)" for st_i in range(2, S + 2))

    # ---- error norm and stiffness estimate, accumulated over the controlled states
    def eterm(E: np.ndarray) -> str:
        return " + ".join(f"{E[j]!r} * W[{OK[j]} + o + l]" for j in range(S + 1) if E[j] != 0.0)

    if M.E is not None:  # one estimate: err = ‖h Σ E_j k_j / sk‖_RMS
        err_acc = [
            f"                    ei = W[R_H + l] * ({eterm(M.E)}) / sk",
            "                    W[R_ACC + l] += ei * ei",
        ]
        err_line = f"                err = math.sqrt(acc * {1.0 / nc!r})"
    else:  # dop853.f: err = h‖e₅‖² / √(nc(‖e₅‖² + 0.01‖e₃‖²)); ‖e₃‖² accumulates in the row ACC3
        err_acc = [
            f"                    e5 = ({eterm(M.E5)}) / sk",
            f"                    e3 = ({eterm(M.E3)}) / sk",
            "                    W[R_ACC + l] += e5 * e5",
            "                    W[R_ACC3 + l] += e3 * e3",
        ]
        err_line = (
            "                den = acc + 0.01 * W[R_ACC3 + l]\n"
            f"                err = hl * acc / math.sqrt({float(nc)!r} * (den if den > 0.0 else 1.0))"
        )
    fac_expo = " * ".join(f"q{kk}" for kk in M.expo_halvings)
    fob_expo = " * ".join(f"q{kk}" for kk in M.beta_halvings) if M.beta_halvings else "1.0"
    c = [
        "            for l in range(nl):",
        "                W[R_ACC + l] = 0.0",
        "                W[R_ACC3 + l] = 0.0",
        "                W[R_STN + l] = 0.0",
        "                W[R_STD + l] = 0.0",
        f"            for i in range({nc}):",
        "                o = i * LANES",
        "                for l in range(nl):",
        f"                    sk = atol + rtol * max(abs(W[{OY} + o + l]), abs(W[{OS} + o + l]))",
        *err_acc,
        f"                    dk = W[{OK[S]} + o + l] - W[{OK[S - 1]} + o + l]",
        f"                    dy = W[{OS} + o + l] - W[{OS6} + o + l]",
        "                    W[R_STN + l] += dk * dk",
        "                    W[R_STD + l] += dy * dy",
        "            for l in range(nl):",
        "                hl = W[R_H + l]",
        "                acc = W[R_ACC + l]",
        "                stn = W[R_STN + l]",
        "                std = W[R_STD + l]",
    ]
    c += [
        err_line,
        "                q1 = math.sqrt(err)",
        "                q2 = math.sqrt(q1)",
        "                q3 = math.sqrt(q2)",
        "                q4 = math.sqrt(q3)",
        "                q5 = math.sqrt(q4)",
        "                q6 = math.sqrt(q5)",
        "                q7 = math.sqrt(q6)",
        f"                fac11 = {fac_expo}",
        f"                fac = min({M.shrink!r}, max({1.0 / M.grow!r}, fac11 / W[R_FOB + l] / {SAFE!r}))",
        "                hacc = hl / fac",
        "                hacc = min(hacc, hl) if W[R_LREJ + l] > 0.0 else hacc",
        f"                hrej = hl / min({M.shrink!r}, fac11 / {SAFE!r})",
        "                active = W[R_ACT + l] > 0.0",
        "                okl = (err <= 1.0) and active",
        "                bad = (not (err < 1e300)) and active",
        "                tl = W[R_T + l]",
        "                tbl = W[R_TB + l]",
        "                tnl = tl + hl",
        "                tnl = tbl if tnl >= tbl - 1e-12 * max(1.0, abs(tbl)) else tnl",
        *metric_lines(OS, "                "),
        (
            f"                mon = monitor({sS(li0)}, {sS(li1)}, mp)"
            if has_mon
            else "                mon = 0.0"
        ),
        "                inside = (dist <= tgt_tol) and (epsn <= eps_tol)",
        "                stiff = 1.0 if (std > 0.0 and hl * hl * stn > "
        f"{M.stiff_boundary**2!r} * std) else 0.0",
        f"                u7 = {k(S, ns - 1)}",
        "                sn = 1.0 if u7 > 0.0 else (-1.0 if u7 < 0.0 else 0.0)",
        "                slv = W[R_SLAST + l]",
        "                chg = 1.0 if (sn != 0.0 and slv != 0.0 and sn != slv) else 0.0",
        "                nacc1 = W[R_NACC + l] + 1.0",
        "                rem = tbl - tnl",
        "                hcl = min(hacc, rem) if rem > 0.0 else hacc",
        "                W[R_TOLD + l] = tl",
        "                W[R_HOLD + l] = hl",
        "                W[R_OK + l] = 1.0 if okl else 0.0",
        "                W[R_T + l] = tnl if okl else tl",
        "                W[R_H + l] = hcl if okl else (hrej if active else 0.0)",
        f"                W[R_FOB + l] = max({fob_expo}, {FACOLD_MIN**M.beta!r}) if okl else W[R_FOB + l]",
        "                W[R_LREJ + l] = 0.0 if okl else (1.0 if active else 0.0)",
        "                W[R_NACC + l] = nacc1 if okl else W[R_NACC + l]",
        "                W[R_NREJ + l] = W[R_NREJ + l] + (1.0 if (active and not okl and not bad) else 0.0)",
        "                W[R_NSTIFF + l] = W[R_NSTIFF + l] + (stiff if okl else 0.0)",
        "                W[R_NSIGN + l] = W[R_NSIGN + l] + (chg if okl else 0.0)",
        "                W[R_SLAST + l] = sn if (okl and sn != 0.0) else slv",
        "                W[R_MAXEPS + l] = max(W[R_MAXEPS + l], epsn) if okl else W[R_MAXEPS + l]",
        "                W[R_MAXMON + l] = max(W[R_MAXMON + l], mon) if okl else W[R_MAXMON + l]",
        "                ttt = W[R_TTT + l]",
        "                W[R_TTT + l] = tnl if (okl and inside and ttt != ttt) else ttt",
        "                fl = 1.0 if bad else 0.0",
        "                fl += 2.0 if (active and not okl and not bad and hrej < hmin) else 0.0",
        "                fl += 4.0 if (okl and am > box) else 0.0",
        "                fl += 8.0 if (okl and inside and stop) else 0.0",
        "                fl += 16.0 if (okl and tnl >= tf) else 0.0",
        "                fl += 32.0 if (okl and nacc1 >= max_steps) else 0.0",
        "                fl += 64.0 if (okl and tnl >= tbl) else 0.0",
        "                fl += 128.0 if (okl and W[R_TNEXT + l] <= tnl) else 0.0",
        "                fl += 256.0 if (okl and inside and ttt != ttt) else 0.0",
        "                W[R_FLAG + l] = fl",
    ]
    ctrl_code = "\n".join(c)

    copy = [
        "            for i in range(NS):",
        "                o = i * LANES",
        "                for l in range(nl):",
        "                    okl = W[R_OK + l] > 0.0",
        f"                    W[{OY} + o + l] = W[{OS} + o + l] if okl else W[{OY} + o + l]",
        f"                    W[{OK[0]} + o + l] = W[{OK[S]} + o + l] if okl else W[{OK[0]} + o + l]",
    ]
    copy_code = "\n".join(copy)

    mon_call = f"monitor(W[{OY + li0 * LN} + l], W[{OY + li1 * LN} + l], mp)" if has_mon else "math.nan"

    def dedent4(code: str) -> str:
        return "\n".join(ln[4:] if ln.startswith("    ") else ln for ln in code.split("\n"))

    stage_code, ctrl_code, copy_code = dedent4(stage_code), dedent4(ctrl_code), dedent4(copy_code)
    L.append(
        _RUN_TEMPLATE.format(
            stage_code=stage_code,
            ctrl_code=ctrl_code,
            copy_code=copy_code,
            load_metrics="\n".join(metric_lines(OY, "    ")),
            yl0=f"W[{OY + li0 * LN} + l]",
            yl1=f"W[{OY + li1 * LN} + l]",
            fob=FACOLD_MIN**M.beta,
            mon_call=mon_call,
        )
    )
    return "\n".join(L) + "\n"


# Hairer's starting step (HNW I, II.4; numpy_path.initial_steps is the same algorithm), for lane l
# once its state, α and noise are loaded: two scalar evaluations of the field
_HINIT = """
@njit(cache=True, error_model='numpy')
def _hinit(W, l, lp, kp, rtol, atol, tf):
    y0 = np.empty(NS)
    f0 = np.empty(NS)
    f1 = np.empty(NS)
    for i in range(NS):
        y0[i] = W[OY + i * LANES + l]
    _rhs1(W, l, y0, f0, lp, kp)
    d0 = 0.0
    d1 = 0.0
    for i in range(NC_):
        sk = atol + rtol * abs(y0[i])
        d0 += (y0[i] / sk) * (y0[i] / sk)
        d1 += (f0[i] / sk) * (f0[i] / sk)
    d0 = math.sqrt(d0 / NC_)
    d1 = math.sqrt(d1 / NC_)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    for i in range(NS):
        f1[i] = y0[i] + h0 * f0[i]
    y1 = f1.copy()
    _rhs1(W, l, y1, f1, lp, kp)
    d2 = 0.0
    for i in range(NC_):
        sk = atol + rtol * abs(y0[i])
        d2 += ((f1[i] - f0[i]) / sk) * ((f1[i] - f0[i]) / sk)
    d2 = math.sqrt(d2 / NC_) / h0
    m = max(d1, d2)
    h1 = max(1e-6, 1e-3 * h0) if m <= 1e-15 else (0.01 / m) ** (1.0 / ORD_)
    h = min(min(100.0 * h0, h1), tf)
    if not (h > 0.0 and h < math.inf):
        h = min(1e-3, tf)
    return h
"""

_DENSE = {
    # Shampine's 4th-order extension of DOPRI5 in the power basis:
    # y(θ) = y₀ + Σ_r F_r θ^{r+1},  F_r = h Σ_j P_{j,r} k_j
    "dopri5": """
NF = 4


@njit(cache=True, error_model='numpy')
def _dense_prep(W, l, lp, kp, F):
    hold = W[R_HOLD + l]
    for i in range(NS):
        for r in range(4):
            acc = 0.0
            for jj in range(7):
                acc += PT[jj, r] * W[OKS[jj] + i * LANES + l]
            F[r, i] = hold * acc


@njit(cache=True, error_model='numpy')
def _dense_eval(W, l, F, th, yb):
    for i in range(NS):
        yb[i] = W[OY + i * LANES + l] + th * (F[0, i] + th * (F[1, i] + th * (F[2, i] + th * F[3, i])))
""",
    # dop853.f's 7th-order extension: three more stages k14..k16 (scalar, this lane only), then
    # F0 = Δy, F1 = h k1 − Δy, F2 = 2Δy − h(k13 + k1), F3..6 = h D k; y_new is rebuilt from the
    # stages (rows OS may already hold an event state)
    "dop853": """
NF = 7


@njit(cache=True, error_model='numpy')
def _dense_prep(W, l, lp, kp, F):
    hold = W[R_HOLD + l]
    K = np.empty((16, NS))
    for jj in range(13):
        for i in range(NS):
            K[jj, i] = W[OKS[jj] + i * LANES + l]
    yin = np.empty(NS)
    for st in range(13, 16):
        for i in range(NS):
            acc = 0.0
            for jj in range(st):
                acc += AX[st, jj] * K[jj, i]
            yin[i] = W[OY + i * LANES + l] + hold * acc
        _rhs1(W, l, yin, K[st], lp, kp)
    for i in range(NS):
        acc = 0.0
        for jj in range(12):
            acc += AX[12, jj] * K[jj, i]
        dy = hold * acc
        F[0, i] = dy
        F[1, i] = hold * K[0, i] - dy
        F[2, i] = 2.0 * dy - hold * (K[12, i] + K[0, i])
        for r in range(4):
            acc = 0.0
            for jj in range(16):
                acc += DX[r, jj] * K[jj, i]
            F[3 + r, i] = hold * acc


@njit(cache=True, error_model='numpy')
def _dense_eval(W, l, F, th, yb):
    for i in range(NS):
        acc = 0.0
        for r in range(6, -1, -1):
            acc = (acc + F[r, i]) * (th if (6 - r) % 2 == 0 else 1.0 - th)
        yb[i] = W[OY + i * LANES + l] + acc
""",
}


def _nested_max(items: list[str]) -> str:
    out = items[0]
    for it in items[1:]:
        out = f"max({out}, {it})"
    return out


_RUN_TEMPLATE = """
@njit(cache=True, error_model='numpy')
def _finish(l, code, W, o_f, o_y):
    k = int(W[R_TRAJ + l])
    for i in range(NS):
        o_y[k, i] = W[OY + i * LANES + l]
    o_f[k, O_T_END] = W[R_T + l]
    o_f[k, O_STATUS] = code
    o_f[k, O_TTT] = W[R_TTT + l]
    o_f[k, O_MAXEPS] = W[R_MAXEPS + l]
    o_f[k, O_MAXMON] = W[R_MAXMON + l]
    o_f[k, O_NACC] = W[R_NACC + l]
    o_f[k, O_NREJ] = W[R_NREJ + l]
    o_f[k, O_NSTIFF] = W[R_NSTIFF + l]
    o_f[k, O_NSIGN] = W[R_NSIGN + l]
    W[R_ACT + l] = 0.0
    W[R_H + l] = 0.0
    W[R_TNEXT + l] = math.inf


@njit(cache=True, error_model='numpy')
def _load(l, k, W, Y0, alpha, cf, bias, seed, lp, kp, mp, t_eval, do_samples, o_samples, o_f, o_y):
    tf = cf[0]
    sigma = cf[12]
    noise_dt = cf[13]
    for i in range(NS):
        W[OY + i * LANES + l] = Y0[k, i]
    W[R_T + l] = 0.0
    W[R_AL + l] = alpha[k]
    W[R_ACT + l] = 1.0
    W[R_FOB + l] = {fob!r}
    W[R_LREJ + l] = 0.0
    W[R_NACC + l] = 0.0
    W[R_NREJ + l] = 0.0
    W[R_NSTIFF + l] = 0.0
    W[R_NSIGN + l] = 0.0
    W[R_TRAJ + l] = k
    W[R_NIDX + l] = 0.0
    for c in range(NP):
        W[ONZ + c * LANES + l] = bias[c] + (sigma * _gauss(seed, k, 0, c) if sigma > 0.0 else 0.0)
    W[R_TB + l] = min(tf, noise_dt) if sigma > 0.0 else tf
    # the starting step: the user's h0, or Hairer's algorithm (cf[3] = 0; needs α and the noise)
    W[R_H + l] = min(cf[3], tf) if cf[3] > 0.0 else _hinit(W, l, lp, kp, cf[1], cf[2], tf)
    if W[R_TB + l] < W[R_H + l]:
        W[R_H + l] = W[R_TB + l]
    u0 = law_u({yl0}, {yl1}, lp)
    W[R_SLAST + l] = 1.0 if u0 > 0.0 else (-1.0 if u0 < 0.0 else 0.0)
    tgx = cf[7]
    tgy = cf[8]
{load_metrics}
    W[R_MAXEPS + l] = epsn
    W[R_MAXMON + l] = {mon_call}
    inside = dist <= cf[9] and epsn <= cf[10]
    W[R_TTT + l] = 0.0 if inside else math.nan
    j = 0
    if do_samples:
        while j < t_eval.shape[0] and t_eval[j] <= 0.0:
            for i in range(NS):
                o_samples[k, j, i] = Y0[k, i]
            j += 1
    W[R_NEXTJ + l] = j
    W[R_TNEXT + l] = t_eval[j] if (do_samples and j < t_eval.shape[0]) else math.inf
    W[R_REFRESH + l] = 1.0
    if am > cf[6]:
        _finish(l, 3.0, W, o_f, o_y)
        return False
    if inside and cf[11] > 0.0:
        _finish(l, 2.0, W, o_f, o_y)
        return False
    return True


@njit(cache=True, error_model='numpy')
def _dense(W, l, lp, kp, t_eval, o_samples):
    k = int(W[R_TRAJ + l])
    j = int(W[R_NEXTJ + l])
    told = W[R_TOLD + l]
    hold = W[R_HOLD + l]
    tnew = W[R_T + l]
    M = t_eval.shape[0]
    F = np.empty((NF, NS))
    yb = np.empty(NS)
    _dense_prep(W, l, lp, kp, F)
    while j < M and t_eval[j] <= tnew:
        _dense_eval(W, l, F, (t_eval[j] - told) / hold, yb)
        for i in range(NS):
            o_samples[k, j, i] = yb[i]
        j += 1
    W[R_NEXTJ + l] = j
    W[R_TNEXT + l] = t_eval[j] if j < M else math.inf


@njit(cache=True, error_model='numpy')
def _gevent(W, l, F, th, tgx, tgy, tgt_tol, eps_tol, yb):
    # event function at t_old + th*h on the dense output (state into yb):
    # max(|(zh_i, zh_j) - target| - tol_z, |eps| - tol_eps), inside where <= 0
    _dense_eval(W, l, F, th, yb)
    e2 = 0.0
    if COUPLED:
        for i in range(NN):
            d = yb[NN + i] - yb[i]
            e2 += d * d
    d0 = yb[LI0] - tgx
    d1 = yb[LI1] - tgy
    return max(math.sqrt(d0 * d0 + d1 * d1) - tgt_tol, math.sqrt(e2) - eps_tol)


@njit(cache=True, error_model='numpy')
def _locate(W, l, lp, kp, tgx, tgy, tgt_tol, eps_tol, stop):
    # entry time into the target neighbourhood inside the accepted step [t_old, t_old + h]
    # (rows OY, OK1..OK7 still hold y0 and the stages): g > 0 at th = 0, g <= 0 at th = 1; the
    # first sign change among th = i/8 is bracketed and refined by Illinois regula falsi to
    # |d th| <= 1e-13; the returned th is on the inside (g <= 0).  With stop, the new state and
    # time become the dense-output state at the event.
    yb = np.empty(NS)
    F = np.empty((NF, NS))
    _dense_prep(W, l, lp, kp, F)
    a = 0.0
    ga = 1.0
    b = 1.0
    gb = -1.0
    for i in range(1, 9):
        th = i / 8.0
        gi = _gevent(W, l, F, th, tgx, tgy, tgt_tol, eps_tol, yb)
        if gi <= 0.0:
            b = th
            gb = gi
            break
        a = th
        ga = gi
    if a == 0.0:
        ga = _gevent(W, l, F, 0.0, tgx, tgy, tgt_tol, eps_tol, yb)
    ga = max(ga, 1e-300)
    side = 0
    for _ in range(60):
        if b - a <= 1e-13:
            break
        c = b - gb * (b - a) / (gb - ga)
        if not (a < c < b):
            c = 0.5 * (a + b)
        gc = _gevent(W, l, F, c, tgx, tgy, tgt_tol, eps_tol, yb)
        if gc <= 0.0:
            b = c
            gb = gc
            if side == -1:
                ga *= 0.5
            side = -1
            if gc == 0.0:
                break
        else:
            a = c
            ga = gc
            if side == 1:
                gb *= 0.5
            side = 1
    W[R_TTT + l] = W[R_TOLD + l] + b * W[R_HOLD + l]
    if stop:
        _gevent(W, l, F, b, tgx, tgy, tgt_tol, eps_tol, yb)
        for i in range(NS):
            W[OS + i * LANES + l] = yb[i]
        W[R_T + l] = W[R_TTT + l]


@njit(cache=True, error_model='numpy', fastmath=FM)
def _refresh(W, lp, kp, nl):
    for i in range(NS):
        for l in range(nl):
            W[OS + i * LANES + l] = W[OY + i * LANES + l]
    _rhs(W, lp, kp, nl)
    for i in range(NS):
        for l in range(nl):
            r = W[R_REFRESH + l] > 0.0
            W[OK1 + i * LANES + l] = W[OKT + i * LANES + l] if r else W[OK1 + i * LANES + l]
    for l in range(nl):
        W[R_REFRESH + l] = 0.0


@njit(nogil=True, cache=True, error_model='numpy', fastmath=FM)
def run_chunk(start, end, Y0, alpha, cf, bias, seed, lp, kp, mp, t_eval, do_samples,
              o_f, o_y, o_samples):
    tf = cf[0]
    rtol = cf[1]
    atol = cf[2]
    hmin = cf[4]
    max_steps = cf[5]
    box = cf[6]
    tgx = cf[7]
    tgy = cf[8]
    tgt_tol = cf[9]
    eps_tol = cf[10]
    stop = cf[11] > 0.0
    sigma = cf[12]
    noise_dt = cf[13]
    if end <= start:
        return
    nl = min(LANES, end - start)
    W = np.zeros(NW)
    for l in range(LANES):
        W[R_TNEXT + l] = math.inf
    nxt = start
    for l in range(nl):
        while nxt < end:
            kk = nxt
            nxt += 1
            if _load(l, kk, W, Y0, alpha, cf, bias, seed, lp, kp, mp, t_eval, do_samples,
                     o_samples, o_f, o_y):
                break
    nact = 0
    for l in range(nl):
        if W[R_ACT + l] > 0.0:
            nact += 1
    _refresh(W, lp, kp, nl)
    while nact > 0:
{stage_code}
{ctrl_code}
        anyflag = False
        for l in range(nl):
            if W[R_FLAG + l] != 0.0:
                anyflag = True
        if anyflag:
            for l in range(nl):
                if int(W[R_FLAG + l]) & 256:
                    _locate(W, l, lp, kp, tgx, tgy, tgt_tol, eps_tol, stop and not (int(W[R_FLAG + l]) & 4))
        if anyflag and do_samples:
            for l in range(nl):
                if W[R_OK + l] > 0.0 and W[R_TNEXT + l] <= W[R_T + l]:
                    _dense(W, l, lp, kp, t_eval, o_samples)
{copy_code}
        if anyflag:
            anyref = False
            for l in range(nl):
                fl = int(W[R_FLAG + l])
                if (fl & ~(128 | 256)) == 0:
                    continue
                code = 0.0
                if fl & 1:
                    code = 4.0
                elif fl & 2:
                    code = 6.0
                elif fl & 4:
                    code = 3.0
                elif fl & 8:
                    code = 2.0
                elif fl & 16:
                    code = 1.0 if W[R_TTT + l] != W[R_TTT + l] else 2.0
                elif fl & 32:
                    code = 5.0
                elif fl & 64:
                    nid = W[R_NIDX + l] + 1.0
                    W[R_NIDX + l] = nid
                    kk = int(W[R_TRAJ + l])
                    for cc in range(NP):
                        W[ONZ + cc * LANES + l] = bias[cc] + sigma * _gauss(seed, kk, int(nid), cc)
                    W[R_TB + l] = min(tf, (nid + 1.0) * noise_dt)
                    W[R_H + l] = min(W[R_H + l], W[R_TB + l] - W[R_T + l])
                    W[R_REFRESH + l] = 1.0
                    anyref = True
                if code != 0.0:
                    _finish(l, code, W, o_f, o_y)
                    nact -= 1
                    while nxt < end:
                        kk = nxt
                        nxt += 1
                        if _load(l, kk, W, Y0, alpha, cf, bias, seed, lp, kp, mp, t_eval, do_samples,
                                 o_samples, o_f, o_y):
                            nact += 1
                            anyref = True
                            break
            if anyref:
                _refresh(W, lp, kp, nl)
"""


# ---------------------------------------------------------------------------------------------
# loading and running
# ---------------------------------------------------------------------------------------------


def _load_module(source: str) -> Any:
    key = hashlib.sha256(source.encode()).hexdigest()[:20]
    if key in _LOADED:
        return _LOADED[key]
    d = cache_dir()
    name = f"dk_sim_{key}"
    path = d / f"{name}.py"
    if not path.exists() or path.read_text() != source:
        tmp = d / f".{name}.{os.getpid()}.tmp"
        tmp.write_text(source)
        os.replace(tmp, path)
    modname = f"designkit_simkernels.{name}"
    spec = importlib.util.spec_from_file_location(modname, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    spec.loader.exec_module(mod)
    _LOADED[key] = mod
    return mod


def _module_for(spec: LoopSpec, monitor: tuple[str, np.ndarray] | None, method: str = "dopri5") -> Any:
    msrc = None if monitor is None else monitor[0]
    key = (
        method,
        spec.mode,
        spec.fi,
        spec.n,
        spec.p,
        spec.A.tobytes(),
        spec.B.tobytes(),
        spec.b.tobytes(),
        spec.C.tobytes(),
        spec.law.kernel_source,
        spec.law.kernel_params,
        msrc,
    )
    mod = _BY_STRUCTURE.get(key)
    if mod is None:  # generating the source costs ~ms: remember it per loop structure
        mod = _load_module(kernel_source_for(spec, msrc, method))
        _BY_STRUCTURE[key] = mod
    return mod


def n_threads() -> int:
    """Worker threads of the compiled path: ``$DESIGNKIT_SIM_THREADS`` or the usable CPU count."""
    env = os.environ.get("DESIGNKIT_SIM_THREADS")
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            pass
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def _run_chunks(run_chunk: Any, N: int, args: tuple) -> None:
    """Split [0, N) into chunks of whole lane blocks and let worker threads pull them (the kernel
    releases the GIL), so a chunk of hard trajectories does not leave the other core idle."""
    nth = n_threads()
    if N <= 2 * LANES or nth == 1:
        run_chunk(0, N, *args)
        return
    n_chunks = int(min(max(2 * nth, math.ceil(N / (8 * LANES))), 16 * nth))
    bounds = [(c * N) // n_chunks for c in range(n_chunks + 1)]
    lock = threading.Lock()
    nxt = [0]
    errors: list[BaseException] = []

    def worker() -> None:
        while True:
            with lock:
                c = nxt[0]
                nxt[0] += 1
            if c >= n_chunks or errors:
                return
            try:
                run_chunk(bounds[c], bounds[c + 1], *args)
            except BaseException as exc:  # pragma: no cover - re-raised below
                errors.append(exc)
                return

    threads = [threading.Thread(target=worker) for _ in range(min(nth, n_chunks))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    if errors:
        raise errors[0]


def integrate_compiled(
    spec: LoopSpec,
    opts: Options,
    Y0: np.ndarray,
    alpha: np.ndarray,
    monitor: tuple[str, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """Integrate the batch with the generated numba kernel; same outputs as ``integrate_numpy``."""
    mod = _module_for(spec, monitor, opts.method)
    if not getattr(mod, "_dk_ready", False):
        _warm_up(mod, spec, monitor, opts.method)
    return _run(mod, spec, opts, Y0, alpha, monitor)


def _tiny_options(spec: LoopSpec, method: str) -> Options:
    return Options(
        t_final=1e-3,
        rtol=1e-6,
        atol=1e-6,
        h0=1e-3,
        h_min=1e-15,
        max_steps=10,
        box=1e9,
        target_tol=1e-30,
        eps_tol=1e-30,
        stop_on_target=False,
        noise_sigma=0.0,
        bias=np.zeros(spec.p),
        seed=0,
        noise_dt=1.0,
        t_eval=None,
        method=method,
    )


def _warm_up(mod: Any, spec: LoopSpec, monitor: tuple[str, np.ndarray] | None, method: str) -> None:
    """Compile the kernel (or load numba's cache) under an exclusive file lock, so that concurrent
    processes (pytest-xdist workers, parallel scripts) compile each kernel once and share it."""
    n = spec.n
    Y0 = np.zeros((1, spec.ns))
    Y0[0, :n] = spec.problem.z_target
    if spec.mode == "coupled":
        Y0[0, n : 2 * n] = spec.problem.z_target
    lock_path = Path(mod.__file__).with_suffix(".lock")
    try:
        import fcntl

        with open(lock_path, "a+") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX)
            try:
                _run(mod, spec, _tiny_options(spec, method), Y0, np.ones(1), monitor)
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)
    except (ImportError, OSError):  # pragma: no cover - no flock: compile without the lock
        _run(mod, spec, _tiny_options(spec, method), Y0, np.ones(1), monitor)
    mod._dk_ready = True


def _run(
    mod: Any,
    spec: LoopSpec,
    opts: Options,
    Y0: np.ndarray,
    alpha: np.ndarray,
    monitor: tuple[str, np.ndarray] | None,
) -> dict[str, np.ndarray]:
    N, ns = Y0.shape
    cf = np.array(
        [
            opts.t_final,
            opts.rtol,
            opts.atol,
            0.0 if opts.h0 is None else float(opts.h0),  # 0: Hairer's starting step (_hinit)
            opts.h_min,
            float(opts.max_steps),
            opts.box,
            float(spec.target[0]),
            float(spec.target[1]),
            opts.target_tol,
            opts.eps_tol,
            1.0 if opts.stop_on_target else 0.0,
            opts.noise_sigma,
            opts.noise_dt,
        ]
    )
    lp = np.array(spec.law.kernel_params, dtype=float) if spec.law.kernel_params else np.zeros(1)
    mp = monitor[1] if monitor is not None else np.zeros(1)
    te = opts.t_eval
    do_s = te is not None
    t_eval = te.astype(float) if do_s else np.zeros(1)
    o_f = np.full((N, len(_OUT)), np.nan)
    o_y = np.full((N, ns), np.nan)
    o_s = np.full((N, t_eval.size, ns), np.nan) if do_s else np.zeros((1, 1, ns))
    args = (
        np.ascontiguousarray(Y0, dtype=float),
        np.ascontiguousarray(alpha, dtype=float),
        cf,
        np.ascontiguousarray(opts.bias, dtype=float),
        int(opts.seed) & 0x7FFFFFFFFFFFFFFF,
        lp,
        np.concatenate([spec.K0.reshape(-1), spec.K1.reshape(-1)]).astype(float),
        mp,
        t_eval,
        do_s,
        o_f,
        o_y,
        o_s,
    )
    _run_chunks(mod.run_chunk, N, args)
    ix = {nm: i for i, nm in enumerate(_OUT)}
    return {
        "Y": o_y,
        "t": o_f[:, ix["T_END"]],
        "status": o_f[:, ix["STATUS"]].astype(np.int64),
        "time_to_target": o_f[:, ix["TTT"]],
        "max_eps": o_f[:, ix["MAXEPS"]],
        "max_monitor": o_f[:, ix["MAXMON"]],
        "n_accepted": o_f[:, ix["NACC"]].astype(np.int64),
        "n_rejected": o_f[:, ix["NREJ"]].astype(np.int64),
        "n_stiff": o_f[:, ix["NSTIFF"]].astype(np.int64),
        "n_sign_changes": o_f[:, ix["NSIGN"]].astype(np.int64),
        "samples": o_s if do_s else None,
    }


def compile_kernel(
    spec: LoopSpec, monitor: tuple[str, np.ndarray] | None = None, method: str = "dopri5"
) -> float:
    """Compile (or load from the on-disk cache) the kernel of ``spec``; returns the seconds it took.

    After the first call in a process the kernel is in memory and this returns ≈ 0.
    """
    t0 = time.perf_counter()
    mod = _module_for(spec, monitor, method)
    if not getattr(mod, "_dk_ready", False):
        _warm_up(mod, spec, monitor, method)
    return time.perf_counter() - t0
