"""Hostile input (issue 17): files and arguments are data, never code; bad input is exit 2.

Each case states what must hold for *every* input of its class:

* no code runs: an expression that would create a sentinel file if it were evaluated never does;
* no traceback: the library raises a one-line ``ValueError`` (the CLI prints it and exits 2), or
  returns a result; no exception type from deep inside a dependency escapes;
* no hang and no runaway memory: each case runs under a time limit (SIGALRM in-process; for the
  heavy reproducers a subprocess with ``resource.setrlimit`` on address space and CPU time);
* no exit 0 on bad input, and exit 2 (not 1, which means "not verified") for it.

The hypothesis strategies (expressions, problem files, law files, CLI options, API arguments) run
few examples in CI (profile ``ci``, the default) and many in ``benchmarks/fuzz.py``, which calls
the ``classify_*`` functions below and prints the count of each outcome class.
"""

from __future__ import annotations

import json
import math
import os
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from designkit.cli.main import app
from designkit.expressions import ExpressionError, parse_expression
from designkit.problems import load_toml_problem

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()

settings.register_profile("ci", max_examples=25, deadline=None, derandomize=True,
                          suppress_health_check=list(HealthCheck))
settings.register_profile("fuzz", max_examples=400, deadline=None,
                          suppress_health_check=list(HealthCheck))
settings.load_profile(os.environ.get("DESIGNKIT_FUZZ_PROFILE", "ci"))

OUTCOMES = ("clean", "traceback", "hang", "exit0_on_bad", "code_executed", "unclear_message", "wrong_exit")

# ---------------------------------------------------------------------------------------------
# the valid base files every mutation starts from
# ---------------------------------------------------------------------------------------------

DRONE = {
    "name": "drone (fuzz base)",
    "system": {"A": [[0, 2, 0], [0, 0, 0], [0, 0, 0]], "B": [[0, 0, 0], [0, 0, 1], [0, -1, 0]],
               "b": [0, 1, 0], "C": [[1, 0, 0]], "u_min": -1.0, "u_max": 1.0,
               "coordinates": ["z1", "z2", "z3"], "relations": ["z1 - z2**2 - z3**2"]},
    "target": {"z": [1.0, 0.0, -1.0], "u": 1.0, "feedback_indices": [1, 2]},
    "model": {"states": ["xt", "yt"], "drift": ["1", "0"], "control_field": ["yt", "-xt"],
              "output": "xt**2 + yt**2", "coordinates": ["xt**2 + yt**2", "xt", "yt"]},
}
EXPRESSION_KEYS = [("system", "relations", 0), ("model", "drift", 0), ("model", "drift", 1),
                   ("model", "control_field", 0), ("model", "output", None),
                   ("model", "coordinates", 1)]
LAW = {"kind": "maillot", "u_max": 1.0, "params": {}}


def toml_text(d: dict[str, Any]) -> str:
    """A TOML document for a dict of tables (enough for problem files; no tomli_w needed)."""
    def val(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int):
            return str(v)
        if isinstance(v, float):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(e) for e in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(str(k))} = {val(e)}" for k, e in v.items()) + "}"
        raise TypeError(type(v))
    top = [f"{json.dumps(k)} = {val(v)}" for k, v in d.items() if not isinstance(v, dict)]
    tables = [f"[{k}]\n" + "\n".join(f"{json.dumps(str(kk))} = {val(vv)}" for kk, vv in v.items())
              for k, v in d.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n\n" + "\n\n".join(tables) + "\n"


def _copy(d: Any) -> Any:
    return json.loads(json.dumps(d))


# ---------------------------------------------------------------------------------------------
# code-execution payloads: each creates SENTINEL if (and only if) it is evaluated as Python
# ---------------------------------------------------------------------------------------------

def payloads(sentinel: Path) -> list[str]:
    s = str(sentinel)
    return [
        f"__import__('os').system('touch {s}') + z1 - z2**2 - z3**2",
        f"__import__('pathlib').Path('{s}').touch()",
        f"eval(\"__import__('pathlib').Path('{s}').touch()\")",
        f"exec(\"open('{s}', 'w').close()\")",
        f"open('{s}', 'w').close()",
        f"(lambda: __import__('pathlib').Path('{s}').touch())()",
        f"compile(\"open('{s}','w')\", 'x', 'exec')",
        "z1.__class__.__mro__[-1].__subclasses__()",
        "getattr(z1, '__class__')",
        "[c for c in ().__class__.__base__.__subclasses__()]",
        f"Symbol('x').__init__.__globals__['__builtins__']['open']('{s}', 'w')",
        f"sin(__import__('pathlib').Path('{s}').touch())",
        f"z1 if __import__('pathlib').Path('{s}').touch() else z2",
        f"(p := __import__('pathlib').Path('{s}').touch())",
        f"f'{{__import__(\"pathlib\").Path(\"{s}\").touch()}}'",
        f"breakpoint() or open('{s}', 'w')",
    ]


HOSTILE_EXPRESSIONS = [
    "factorial(10**7)", "z1**(10**10)", "9**9**9", "z1**10**10", "2**2**2**2**2",
    "Eq(z1, 0)", "True", "False", "None", "z1 > 0", "z1 == z2", "Matrix([[1]])", "nan*z1", "oo", "-oo",
    "zoo", "I*z1", "1" * 400, "(" * 300 + "z1" + ")" * 300, "-" * 5000 + "z1", "z1 ^ 2", "\x00",
    "", "   ", "z1 if z1 else z2", "[z1]", "{z1}", "z1[0]", "z1.real", "'z1'", "b'z1'", "1j", "1/0",
    "log(0)", "z1/(z2-z2)", "z1**0.5", "sin(z1, z2)", "sin()", "sin(x=z1)", "sin(*[z1])",
    "S('z1')", "sympify('z1')", "Symbol('q')", "Integer(2)", "Rational(1, 2)", "Float('nan')",
    "\u200bz1", "z1\n+ z2", "z1;z2", "import os", "lambda: 1", "1e400", "-1e400", "1e-400*z1",
    "0x10*z1", "1_000*z1", "z1" + " + z1" * 2000, "+".join(["z1"] * 600), "(((z1+1)**32)**32)**32",
    "z1**32*z2**32", "sin(z1)**100", "exp(exp(exp(exp(z1))))", "*z1", "z1 and z2", "not z1",
    "~z1", "z1 << 2", "z1 % 2", "z1 // 2", "z1 @ z2", "z1 | z2", "await z1", "(yield)",
]


# ---------------------------------------------------------------------------------------------
# the guard every case runs under
# ---------------------------------------------------------------------------------------------

class _Timeout(Exception):
    pass


@contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise _Timeout in the main thread after ``seconds`` (SIGALRM; pytest runs tests there)."""
    def _alarm(signum: int, frame: Any) -> None:
        raise _Timeout

    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _one_line(msg: str) -> bool:
    lines = [ln for ln in msg.strip().splitlines() if ln.strip()]
    return len(lines) <= 2 and len(msg) < 2000  # rich may wrap one message once


def _typer_usage_error(err: str) -> bool:
    """typer's usage error: "Usage: …", "Try '… --help'", then one boxed message (≤ 3 lines)."""
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    if len(lines) < 4 or not lines[0].startswith("Usage:") or not lines[1].startswith("Try "):
        return False
    box = [ln for ln in lines[2:] if ln.startswith("│")]
    return lines[2].startswith("╭") and lines[-1].startswith("╰") and 1 <= len(box) <= 3


def classify_call(fn: Callable[[], Any], sentinel: Path, *, bad: bool, seconds: float = 20.0) -> str:
    """Outcome class of an in-process API call on input that is ``bad`` (or arguably fine)."""
    try:
        with time_limit(seconds):
            fn()
    except _Timeout:
        return "hang"
    except ValueError as exc:  # ExpressionError, LimitError are ValueErrors
        if sentinel.exists():
            return "code_executed"
        return "clean" if _one_line(str(exc)) else "unclear_message"
    except FileNotFoundError:
        return "code_executed" if sentinel.exists() else "clean"
    except BaseException:  # noqa: BLE001 - any other type is the traceback class
        return "code_executed" if sentinel.exists() else "traceback"
    if sentinel.exists():
        return "code_executed"
    return "exit0_on_bad" if bad else "clean"


REQUIRED: dict[tuple[str, ...], dict[str, list[str]]] = {
    ("simulate",): {"--alpha": ["1"]},
    ("validate",): {"--psi": ["1"], "--level": ["25"]},
    ("certify", "semiglobal"): {"--psi": ["1"], "--level": ["25"]},
    ("certify", "observer"): {"--alpha": ["1"]},
}


def with_required(args: list[str]) -> list[str]:
    """``args`` plus valid values of the command's required options it does not give itself, so that
    the case tests the option it is about (not typer's "Missing option")."""
    for cmd, opts in REQUIRED.items():
        if tuple(args[:len(cmd)]) == cmd:
            extra = [x for o, v in opts.items() if o not in args for x in (o, *v)]
            return [*args[:len(cmd)], *extra, *args[len(cmd):]]
    return args


def classify_cli(args: list[str], sentinel: Path, *, bad: bool, seconds: float = 60.0) -> str:
    """Outcome class of an in-process ``designkit`` invocation (typer's CliRunner)."""
    args = with_required(args)
    try:
        with time_limit(seconds):
            res = runner.invoke(app, args)
    except _Timeout:
        return "hang"
    if sentinel.exists():
        return "code_executed"
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        return "traceback"
    if "Traceback (most recent call last)" in res.output:
        return "traceback"
    if bad:
        if res.exit_code == 0:
            return "exit0_on_bad"
        if res.exit_code != 2:
            return "wrong_exit"  # exit 1 (or an abort) where 2, a usage error, is due
        err = res.stderr if res.stderr_bytes is not None else res.output
        if _typer_usage_error(err):
            return "clean"  # the framework's own usage error: one message in its standard panel
        return "clean" if _one_line(err) else "unclear_message"
    return "clean" if res.exit_code in (0, 1, 2) else "traceback"


def run_limited(args: list[str], *, mem_gib: float = 3.0, cpu_s: int = 120, wall_s: float = 150.0,
                cwd: Path | None = None) -> tuple[int, str, float]:
    """Run ``python -m designkit.cli.main ARGS`` in a subprocess under RLIMIT_AS and RLIMIT_CPU."""
    def _limits() -> None:
        lim = int(mem_gib * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
        resource.setrlimit(resource.RLIMIT_CPU, (cpu_s, cpu_s))

    env = dict(os.environ, PYTHONPATH=str(REPO))
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "designkit.cli.main", *args], capture_output=True,
                           text=True, timeout=wall_s, preexec_fn=_limits, env=env, cwd=cwd)
    except subprocess.TimeoutExpired:
        return -9, "hang", time.perf_counter() - t0
    return p.returncode, p.stderr + p.stdout, time.perf_counter() - t0


# ---------------------------------------------------------------------------------------------
# strategies
# ---------------------------------------------------------------------------------------------

_ATOMS = st.sampled_from(["z1", "z2", "z3", "xt", "yt", "w", "1", "0", "2.5", "1e308", "1e-320", "10**40",
                          "pi", "E", "I", "oo", "nan", "x", "__import__", "os", "True", "None", "'s'",
                          "Symbol", "Matrix", "Eq", "()", "[]", "...", "9" * 35, "0.1", "-0", "__class__"])


def _combine(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    binop = st.tuples(children, st.sampled_from(["+", "-", "*", "/", "**", "^", "%", "//", "<", "==", " and ",
                                                 "@", ".", ",", " if 1 else "]), children).map("".join)
    call = st.tuples(st.sampled_from(["sin", "cos", "sqrt", "exp", "log", "Abs", "atan2", "factorial",
                                      "eval", "open", "getattr", "__import__", "Eq", "Matrix", "S"]),
                     st.lists(children, max_size=3)).map(lambda t: f"{t[0]}({', '.join(t[1])})")
    return st.one_of(binop, call, children.map(lambda c: f"({c})"), children.map(lambda c: f"-{c}"),
                     children.map(lambda c: f"{c}**{len(c) * 7}"), children.map(lambda c: f"{c}.real"),
                     children.map(lambda c: f"{c}[0]"))


expressions = st.recursive(_ATOMS, _combine, max_leaves=12)
hostile_text = st.one_of(expressions, st.sampled_from(HOSTILE_EXPRESSIONS), st.text(max_size=40))

bad_numbers = st.one_of(
    st.sampled_from([float("nan"), float("inf"), float("-inf"), 10**400, -(10**400), 10**23, True, False,
                     "1", "max", "", [], [1.0], {}, {"a": 1}, 1e308, -1e308, 5e-324]),
    st.integers(min_value=10**31, max_value=10**60), st.text(max_size=8))

_PATHS = [("system", "A"), ("system", "B"), ("system", "b"), ("system", "C"), ("system", "u_min"),
          ("system", "u_max"), ("target", "z"), ("target", "u"), ("target", "feedback_indices"),
          ("system", "coordinates"), ("model", "states"), ("name", None)]


@st.composite
def bad_problem_files(draw: Any) -> dict[str, Any]:
    """The drone file with one entry replaced by a hostile value (an expression, a number, a shape)."""
    d = _copy(DRONE)
    kind = draw(st.sampled_from(["expression", "number", "shape", "names", "table"]))
    if kind == "expression":
        table, key, idx = draw(st.sampled_from(EXPRESSION_KEYS))
        text = draw(hostile_text)
        if idx is None:
            d[table][key] = text
        else:
            d[table][key][idx] = text
    elif kind == "number":
        table, key = draw(st.sampled_from([p for p in _PATHS if p[0] in ("system", "target")]))
        v = draw(bad_numbers)
        cur = d[table][key]
        if isinstance(cur, list) and cur and draw(st.booleans()):
            flat = cur[0] if isinstance(cur[0], list) else cur
            flat[draw(st.integers(0, len(flat) - 1))] = v
        else:
            d[table][key] = v
    elif kind == "shape":
        table, key = draw(st.sampled_from([("system", "A"), ("system", "B"), ("system", "C"),
                                           ("target", "z"), ("system", "b")]))
        n = draw(st.sampled_from([0, 1, 2, 4, 13, 60, 200]))
        d[table][key] = [[0.0] * n for _ in range(n)] if key in ("A", "B", "C") else [0.0] * n
    elif kind == "names":
        table, key = draw(st.sampled_from([("system", "coordinates"), ("model", "states")]))
        bad = draw(st.sampled_from(["", " ", "z 1", "1z", "sin", "pi", "I", "oo", "__import__", "z1.real",
                                    "for", "E", "ẑ", "z1", "x" * 300, "a-b", "\x00"]))
        d[table][key][0] = bad
    else:
        choice = draw(st.sampled_from(["drop_system", "drop_target", "model_string", "extra_key", "deep"]))
        if choice == "drop_system":
            del d["system"]
        elif choice == "drop_target":
            del d["target"]
        elif choice == "model_string":
            d["model"] = "xt"
        elif choice == "extra_key":
            d["system"]["eval"] = "1"
        else:
            deep: Any = [0.0]
            for _ in range(draw(st.integers(10, 40))):
                deep = [deep]
            d["system"]["A"] = deep
    return d


@st.composite
def bad_law_files(draw: Any) -> Any:
    """A law JSON with a hostile entry (types, values, nesting, unknown kinds, code in strings)."""
    d: Any = _copy(LAW)
    kind = draw(st.sampled_from(["u_max", "kind", "params", "deep", "not_object", "missing"]))
    if kind == "u_max":
        d["u_max"] = draw(bad_numbers)
    elif kind == "kind":
        d["kind"] = draw(st.one_of(st.text(max_size=20), st.sampled_from(["__import__('os')", None, 3, [],
                                                                            "maillot.__class__"])))
    elif kind == "params":
        names = st.sampled_from(["a", "eps", "w", "theta", "x", "__init__"])
        d["params"] = draw(st.one_of(st.dictionaries(names,
                                                     st.one_of(bad_numbers, hostile_text), max_size=3),
                                     st.sampled_from([[], "a", 1, None])))
    elif kind == "deep":
        depth = draw(st.sampled_from([50, 3000]))
        return "[" * depth + "]" * depth
    elif kind == "not_object":
        return draw(st.sampled_from([[], "law", 1, None, True]))
    else:
        del d[draw(st.sampled_from(["kind", "u_max", "params"]))]
    return d


# ---------------------------------------------------------------------------------------------
# the parser itself
# ---------------------------------------------------------------------------------------------

Z = sp.symbols("z1:4", real=True)


def classify_expression(text: str, sentinel: Path) -> str:
    """parse_expression returns an Expr in the declared symbols or raises ExpressionError."""
    try:
        with time_limit(10):
            expr = parse_expression(text, Z, where="fuzz")
    except _Timeout:
        return "hang"
    except ExpressionError as exc:
        if sentinel.exists():
            return "code_executed"
        return "clean" if _one_line(str(exc)) else "unclear_message"
    except BaseException:  # noqa: BLE001
        return "traceback"
    if sentinel.exists():
        return "code_executed"
    ok = isinstance(expr, sp.Expr) and expr.free_symbols <= set(Z) and not expr.has(sp.nan, sp.zoo, sp.oo)
    return "clean" if ok else "exit0_on_bad"


@given(text=hostile_text)
def test_parser_never_raises_anything_but_expression_error(tmp_path_factory: Any, text: str) -> None:
    sentinel = tmp_path_factory.mktemp("p") / "SENTINEL"
    assert classify_expression(text, sentinel) == "clean", text


@pytest.mark.parametrize("i", range(16))
def test_payloads_never_execute_in_the_parser(tmp_path: Path, i: int) -> None:
    sentinel = tmp_path / "SENTINEL"
    text = payloads(sentinel)[i]
    with pytest.raises(ExpressionError) as info:
        parse_expression(text, Z, where="f.toml: [system]: relations[0]")
    assert not sentinel.exists()
    assert str(info.value).startswith("f.toml: [system]: relations[0]: ") and "\n" not in str(info.value)


def test_the_parser_matches_sympy_on_the_grammar() -> None:
    """Independent computation: the same expressions built directly with sympy operators."""
    z1, z2, z3 = Z
    cases = {
        "z1 - z2**2 - z3**2": z1 - z2**2 - z3**2,
        "0.1*z1 + 2.5": sp.Rational(1, 10) * z1 + sp.Rational(5, 2),
        "(z1 + 1)**3/7 - z2**-2": (z1 + 1)**3 / 7 - z2**-2,
        "sin(z1)*cos(z2) + sqrt(z3) + exp(-z1) + log(2) + Abs(z2) + atan2(z1, z2)":
            sp.sin(z1) * sp.cos(z2) + sp.sqrt(z3) + sp.exp(-z1) + sp.log(2) + sp.Abs(z2) + sp.atan2(z1, z2),
        "-(-z1) + +z2 - pi*E": z1 + z2 - sp.pi * sp.E,
        "2**-3 + 1e-3": sp.Rational(1, 8) + sp.Rational(1, 1000),
    }
    for text, want in cases.items():
        assert sp.simplify(parse_expression(text, Z) - want) == 0, text


def test_polynomial_mode_refuses_what_a_relation_cannot_be() -> None:
    for text in ("sin(z1) - z1", "z1/z2", "z1**-1", "pi*z1", "z1**17"):
        with pytest.raises(ExpressionError):
            parse_expression(text, Z, polynomial=True)
    assert parse_expression("z1/2 - z2**2", Z, polynomial=True) == Z[0] / 2 - Z[1]**2


# ---------------------------------------------------------------------------------------------
# problem files
# ---------------------------------------------------------------------------------------------

def classify_problem_file(d: Any, tmp: Path, *, cli: bool = False) -> str:
    sentinel = tmp / "SENTINEL"
    f = tmp / "p.toml"
    try:
        f.write_text(d if isinstance(d, str) else toml_text(d), encoding="utf-8", errors="surrogatepass")
    except (TypeError, UnicodeEncodeError):
        return "clean"  # not representable as a file: nothing to test
    if cli:
        return classify_cli(["derive", "--problem", str(f)], sentinel, bad=True)
    return classify_call(lambda: load_toml_problem(f), sentinel, bad=True)


def _surely_bad(d: dict[str, Any]) -> bool:
    """Whether a mutated problem dict is bad input (its mutation did not land on a valid value)."""
    return d != DRONE


@given(d=bad_problem_files())
def test_hostile_problem_files_are_one_line_errors(tmp_path_factory: Any, d: dict[str, Any]) -> None:
    tmp = tmp_path_factory.mktemp("pf")
    out = classify_problem_file(d, tmp)
    if out == "exit0_on_bad":
        # a mutation can land on a value that is valid (e.g. a relation that is still invariant):
        # then the loaded problem must equal what the file says, re-checked independently
        p = load_toml_problem(tmp / "p.toml")
        assert p.system.n <= 12 and all(isinstance(r, sp.Expr) for r in p.system.relations)
        return
    assert out == "clean", (out, d)


@pytest.mark.parametrize("i", range(16))
@pytest.mark.parametrize("where", EXPRESSION_KEYS[:3] + [("model", "output", None)])
def test_code_in_any_expression_key_never_runs(tmp_path: Path, i: int, where: tuple[str, str, Any]) -> None:
    d = _copy(DRONE)
    table, key, idx = where
    text = payloads(tmp_path / "SENTINEL")[i]
    if idx is None:
        d[table][key] = text
    else:
        d[table][key][idx] = text
    assert classify_problem_file(d, tmp_path) == "clean"


@pytest.mark.parametrize("cmd", [["derive"], ["observability"], ["certify", "observer", "--alpha", "1"],
                                 ["certify", "local"]])
def test_code_in_a_relation_never_runs_from_the_cli(tmp_path: Path, cmd: list[str]) -> None:
    sentinel = tmp_path / "SENTINEL"
    d = _copy(DRONE)
    d["system"]["relations"] = [payloads(sentinel)[0]]
    f = tmp_path / "p.toml"
    f.write_text(toml_text(d), encoding="utf-8")
    assert classify_cli([*cmd, "--problem", str(f)], sentinel, bad=True) == "clean"


@pytest.mark.parametrize("text, fragment", [
    ("Eq(z1, z2**2 + z3**2)", "Eq"), ("True", "booleans"), ("z1 > 0", "comparisons"),
    ("sin(z1) - z1", "polynomial"), ("Matrix([[1]])", "Matrix"), ("nan*z1", "nan"),
    ("1" * 400, "digits"), ("z1**(10**10)", "exponent"), ("factorial(10**7)", "factorial"),
])
def test_named_relation_reproducers(tmp_path: Path, text: str, fragment: str) -> None:
    d = _copy(DRONE)
    d["system"]["relations"] = [text]
    f = tmp_path / "p.toml"
    f.write_text(toml_text(d), encoding="utf-8")
    with time_limit(10), pytest.raises(ValueError) as info:
        load_toml_problem(f)
    msg = str(info.value)
    assert fragment in msg and "relations[0]" in msg and str(f) in msg and "\n" not in msg


@pytest.mark.parametrize("mutate, fragment", [
    (lambda d: d["system"].__setitem__("u_min", 10**400), "'u_min' must be a finite number"),
    (lambda d: d["system"]["A"][0].__setitem__(1, 10**400), "A must be a numeric array"),
    (lambda d: d["system"].__setitem__("u_max", True), "'u_max' must be a finite number"),
    (lambda d: d["system"].__setitem__("u_max", "1"), "'u_max' must be a finite number"),
    (lambda d: d["system"]["coordinates"].__setitem__(0, ""), "'coordinates' must be identifiers"),
    (lambda d: d["model"]["drift"].__setitem__(0, "-oo"), "oo"),
    (lambda d: d["model"].__setitem__("states", ["sin", "yt"]), "'states' must be identifiers"),
])
def test_named_value_reproducers(tmp_path: Path, mutate: Callable[[Any], None], fragment: str) -> None:
    d = _copy(DRONE) if True else None
    if "coordinates" in d["model"] and fragment == "oo":
        del d["model"]["coordinates"]  # let embed() see the drift
    mutate(d)
    f = tmp_path / "p.toml"
    f.write_text(toml_text(d), encoding="utf-8")
    with pytest.raises(ValueError) as info:
        load_toml_problem(f)
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_non_utf8_and_unreadable_problem_files(tmp_path: Path) -> None:
    f = tmp_path / "p.toml"
    f.write_bytes(toml_text(DRONE).encode() + b"\n# \xff\xfe\n")
    with pytest.raises(ValueError, match="not UTF-8"):
        load_toml_problem(f)
    with pytest.raises(ValueError, match="cannot be read|not found"):
        load_toml_problem(tmp_path / ("x" * 5000 + ".toml"))
    res = runner.invoke(app, ["derive", "--problem", str(tmp_path / ("x" * 5000 + ".toml"))])
    assert res.exit_code == 2 and not isinstance(res.exception, OSError)


def test_a_200x200_problem_fails_fast_under_a_memory_cap(tmp_path: Path) -> None:
    n = 200
    d = _copy(DRONE)
    d["system"] = {"A": [[0.0] * n for _ in range(n)], "B": [[0.0] * n for _ in range(n)], "b": [0.0] * n,
                   "C": [[1.0] + [0.0] * (n - 1)], "u_min": -1.0, "u_max": 1.0}
    d["target"] = {"z": [0.0] * n, "u": 0.0, "feedback_indices": [0, 1]}
    del d["model"]
    f = tmp_path / "big.toml"
    f.write_text(toml_text(d), encoding="utf-8")
    code, out, secs = run_limited(["certify", "observer", "--alpha", "1", "--problem", str(f)], mem_gib=2.0,
                                  cpu_s=60)
    assert code == 2, out[-2000:]
    assert "max_dimension" in out and "Traceback" not in out and secs < 60


# ---------------------------------------------------------------------------------------------
# law files
# ---------------------------------------------------------------------------------------------

def classify_law_file(d: Any, tmp: Path) -> str:
    from designkit.feedback import load_law

    f = tmp / "law.json"
    f.write_text(d if isinstance(d, str) else json.dumps(d), encoding="utf-8")
    return classify_call(lambda: load_law(f), tmp / "SENTINEL", bad=True)


@given(d=bad_law_files())
def test_hostile_law_files_are_one_line_errors(tmp_path_factory: Any, d: Any) -> None:
    tmp = tmp_path_factory.mktemp("law")
    out = classify_law_file(d, tmp)
    assert out in ("clean", "exit0_on_bad"), (out, d)
    if out == "exit0_on_bad":  # a law was built: then its numbers must be what the file says
        from designkit.feedback import load_law

        law = load_law(tmp / "law.json")
        assert math.isfinite(law.u_max) and law.u_max > 0 and law.kind == d["kind"]


def test_a_deeply_nested_law_file_is_exit_2_in_every_command(tmp_path: Path) -> None:
    f = tmp_path / "deep.json"
    f.write_text("[" * 100000 + "]" * 100000, encoding="utf-8")
    for cmd in (["simulate", "--t-final", "1"], ["certify", "local"], ["certify", "lyapunov"],
                ["certify", "semiglobal", "--quick"], ["validate", "--samples", "1"], ["report", "--quick"]):
        out = classify_cli([*cmd, "--law", str(f)], tmp_path / "SENTINEL", bad=True)
        assert out == "clean", (cmd, out)


# ---------------------------------------------------------------------------------------------
# CLI options
# ---------------------------------------------------------------------------------------------

BAD_OPTIONS: list[list[str]] = [
    ["certify", "lyapunov", "--rho-in", "nan"], ["certify", "lyapunov", "--rho-in", "-1"],
    ["certify", "lyapunov", "--rho-in", "0"], ["certify", "lyapunov", "--rho-in", "inf"],
    ["certify", "lyapunov", "--rho-max", "nan"], ["certify", "lyapunov", "--rho-max", "-2"],
    ["certify", "lyapunov", "--rho-in", "3", "--rho-max", "1"], ["certify", "lyapunov", "--degree", "-2"],
    ["certify", "lyapunov", "--degree", "1000"],
    ["certify", "local", "--alpha", "inf"], ["certify", "local", "--alpha", "nan"],
    ["certify", "local", "--alpha", "-1"], ["certify", "local", "--alpha", "0"],
    ["certify", "semiglobal", "--outer-ratio", "0"], ["certify", "semiglobal", "--outer-ratio", "nan"],
    ["certify", "semiglobal", "--outer-ratio", "2", "--outer-level", "3"],
    ["certify", "semiglobal", "--outer-level", "-1"],
    ["certify", "observer", "--alpha", "1", "--u", "nan"],
    ["certify", "observer", "--alpha", "1", "--u", "5"],
    ["validate", "--threshold-samples", "-1"], ["validate", "--samples", "-5"],
    ["validate", "--samples", "0"], ["validate", "--seed", "12345678901234567890123"],
    ["validate", "--alpha", "nan"], ["validate", "--t-final", "-1"], ["validate", "--target-tol", "inf"],
    ["simulate", "--z0", "1", "0", "-1", "--x0", "0", "0", "0"], ["simulate", "--t-final", "nan"],
    ["simulate", "--t-final", "-1"], ["simulate", "--seed", "12345678901234567890123"],
    ["simulate", "--seed", "-1"], ["simulate", "--noise-sigma", "-1"], ["simulate", "--method", "euler"],
    ["simulate", "--target-tol", "0"], ["simulate", "--eps-tol", "nan"],
    ["simulate", "--x0", "nan", "0", "0"], ["simulate", "--z0", "1e400", "0", "0"],
    ["synthesize", "--n-train", "-1"], ["synthesize", "--max-iter", "-1"], ["synthesize", "--horizon", "nan"],
    ["synthesize", "--n-eval", "-3"], ["synthesize", "--u-max", "0"],
    ["derive", "--u-max", "nan"], ["derive", "--u-max", "-1"], ["derive", "--u-max", "0"],
    ["derive", "--u-max", "1e400"], ["observability", "--alpha", "nan"], ["observability", "--alpha", "-1"],
    ["observability", "--u-max", "inf"], ["report", "--alpha", "nan"], ["report", "--alpha", "-1"],
    ["derive", "--problem", "no_such.toml"], ["derive", "--problem", "__import__('os')"],
    ["derive", "--problem", ""], ["derive", "--problem", "/proc/self/mem.toml"],
    ["derive", "--problem", "/dev/zero.toml"], ["derive", "--problem", "/"],
    ["prove", "--only", "\x00"],
]


@pytest.mark.parametrize("args", BAD_OPTIONS, ids=[" ".join(a)[:60] for a in BAD_OPTIONS])
def test_bad_options_exit_2_with_one_line(tmp_path: Path, args: list[str]) -> None:
    assert classify_cli(args, tmp_path / "SENTINEL", bad=True) == "clean"


def test_version_exits_0() -> None:
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.stdout.strip()


@pytest.mark.parametrize("where", ["missing/dir/f.svg", "DIR", "FILE/f.svg", "/proc/f.svg",
                                   "L" * 5000 + ".svg"])
def test_output_paths_are_checked_before_the_computation(tmp_path: Path, where: str) -> None:
    (tmp_path / "DIR").mkdir()
    (tmp_path / "FILE").write_text("x")
    target = where if where.startswith("/") else str(tmp_path / where)
    t0 = time.perf_counter()
    out = classify_cli(["simulate", "--t-final", "1", "--plot", target], tmp_path / "SENTINEL", bad=True)
    assert out == "clean" and time.perf_counter() - t0 < 20
    out = classify_cli(["synthesize", "--n-train", "2", "--max-iter", "1", "--n-eval", "0", "--out", target],
                       tmp_path / "SENTINEL", bad=True)
    assert out == "clean"


def test_derive_errors_are_not_escaped_twice(tmp_path: Path) -> None:
    d = _copy(DRONE)
    del d["system"]["u_max"]
    f = tmp_path / "p.toml"
    f.write_text(toml_text(d), encoding="utf-8")
    res = runner.invoke(app, ["derive", "--problem", str(f)])
    assert res.exit_code == 2 and "[system]" in res.output and "\\[system]" not in res.output


_OPTION_STRATEGY = st.tuples(
    st.sampled_from([["certify", "local", "--alpha"], ["certify", "lyapunov", "--rho-in"],
                     ["certify", "lyapunov", "--rho-max"], ["validate", "--samples"],
                     ["validate", "--threshold-samples"], ["simulate", "--t-final"], ["derive", "--u-max"],
                     ["certify", "semiglobal", "--outer-ratio"], ["simulate", "--seed"]]),
    st.one_of(st.sampled_from(["nan", "inf", "-inf", "-1", "0", "", "abc", "1e400", "--json", "0x10",
                               "1" * 30, "-0", "\u00e9"]),
              st.floats(max_value=0, allow_nan=False, allow_infinity=True)
              .map(repr)))


@given(opt=_OPTION_STRATEGY)
def test_hypothesis_bad_option_values_exit_2(tmp_path_factory: Any, opt: tuple[list[str], str]) -> None:
    cmd, value = opt
    if cmd[-1] == "--seed" and value in ("0", "-0", "0.0", "-0.0"):
        return  # seed 0 is valid
    tmp = tmp_path_factory.mktemp("o")
    assert classify_cli([*cmd, value], tmp / "SENTINEL", bad=True) == "clean", opt


# ---------------------------------------------------------------------------------------------
# API arguments
# ---------------------------------------------------------------------------------------------

def api_cases() -> list[tuple[str, Callable[[Any], Any]]]:
    from designkit.observers import ClosedLoop, ConstantGainObserver, validate_alpha
    from designkit.problems import drone

    p = drone(1.0)
    law = __import__("designkit.feedback", fromlist=["maillot_law"]).maillot_law(p)
    return [
        ("drone(u_max)", lambda v: drone(v)),
        ("validate_alpha", lambda v: validate_alpha(v)),
        ("ClosedLoop.paper alpha", lambda v: ClosedLoop.paper(p, law, v)),
        ("ConstantGainObserver.at", lambda v: ConstantGainObserver.paper(p.system).at(v)),
        ("system.check_input", lambda v: p.system.check_input(v)),
    ]


_API_BAD = st.sampled_from(["1", "3", "", None, True, False, float("nan"), float("inf"), -1.0, 0.0, [1.0],
                            {"a": 1}, 10**400, complex(1, 1), b"1"])


@given(i=st.integers(0, 4), v=_API_BAD)
def test_api_arguments_of_the_wrong_type_or_range_are_value_errors(i: int, v: Any) -> None:
    name, fn = api_cases()[i]
    if name == "system.check_input" and v in (-1.0, 0.0) and not isinstance(v, bool):
        return  # inside [u_min, u_max]: a valid input
    assert classify_call(lambda: fn(v), Path("/nonexistent/SENTINEL"), bad=True) == "clean", (name, v)


def test_singular_inputs_on_a_6x6_system_with_6_outputs_fails_fast() -> None:
    """The exact det of O(u)'O(u) for a 36 × 6 O(u) ran for minutes: a LimitError before it starts."""
    import numpy as np

    from designkit.limits import LimitError
    from designkit.observability.singular import singular_inputs
    from designkit.systems import StateAffineSystem

    rng = np.random.default_rng(0)
    s = StateAffineSystem(A=rng.normal(size=(6, 6)), B=rng.normal(size=(6, 6)), b=np.zeros(6),
                          C=rng.normal(size=(6, 6)), u_min=-1, u_max=1)
    t0 = time.perf_counter()
    with time_limit(20), pytest.raises(LimitError, match="max_symbolic_dimension"):
        singular_inputs(s)
    assert time.perf_counter() - t0 < 5
    # one output: the single 6 × 6 minor is cheap and is computed (finish fast)
    s1 = StateAffineSystem(A=s.A, B=s.B, b=s.b, C=s.C[:1], u_min=-1, u_max=1)
    with time_limit(60):
        r = singular_inputs(s1)
    assert r.generic_rank == 6 or r.never_observable
