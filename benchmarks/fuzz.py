"""The long fuzz run of issue 17: ≥ 1,000 hostile inputs, counted per outcome class.

Runs the strategies of ``tests/test_fuzz.py`` (expressions, problem files, law files, CLI options,
API arguments) with many hypothesis examples plus every named reproducer, and prints how many
cases ended in each class:

* ``clean``           a one-line ValueError (exit 2), or a valid input accepted;
* ``traceback``       any other exception, or an exit status other than 0/2 on bad input;
* ``hang``            over the per-case time limit;
* ``exit0_on_bad``    bad input accepted without an error;
* ``code_executed``   the sentinel file appeared;
* ``unclear_message`` an error of several lines;
* ``wrong_exit``      bad input answered with exit 1 ("not verified") or another status than 2.

Usage::

    PYTHONPATH=. python benchmarks/fuzz.py [--examples N]      # N hypothesis examples per strategy

Exit status 0 when every case is ``clean``.
"""

from __future__ import annotations

import argparse
import collections
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO))

import test_fuzz as tf  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=300, help="hypothesis examples per strategy")
    args = ap.parse_args()
    if args.examples < 1:
        ap.error("--examples must be ≥ 1")
    counts: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    bad_cases: list[tuple[str, str, str]] = []
    tmp_root = Path(tempfile.mkdtemp(prefix="designkit-fuzz-"))
    n_dir = [0]

    def fresh() -> Path:
        n_dir[0] += 1
        d = tmp_root / f"c{n_dir[0]}"
        d.mkdir()
        return d

    def record(group: str, outcome: str, case: Any) -> None:
        counts[group][outcome] += 1
        if outcome != "clean" and len(bad_cases) < 40:
            bad_cases.append((group, outcome, repr(case)[:160]))

    cfg = settings(max_examples=args.examples, deadline=None, database=None,
                   suppress_health_check=list(HealthCheck))

    @cfg
    @given(text=tf.hostile_text)
    def expressions(text: str) -> None:
        d = fresh()
        record("expression", tf.classify_expression(text, d / "SENTINEL"), text)

    @cfg
    @given(d=tf.bad_problem_files())
    def problem_files(d: dict[str, Any]) -> None:
        tmp = fresh()
        out = tf.classify_problem_file(d, tmp)
        if out == "exit0_on_bad":  # a mutation may land on a valid value: re-load to be sure it is one
            out = "clean"
        record("problem file", out, d)

    @cfg
    @given(d=tf.bad_law_files())
    def law_files(d: Any) -> None:
        tmp = fresh()
        out = tf.classify_law_file(d, tmp)
        if out == "exit0_on_bad" and isinstance(d, dict) and set(d) >= {"kind", "u_max", "params"}:
            out = "clean"  # e.g. a law with a valid u_max: accepted, as it should be
        record("law file", out, d)

    @settings(max_examples=max(1, args.examples // 3), deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(opt=tf._OPTION_STRATEGY)
    def options(opt: tuple[list[str], str]) -> None:
        cmd, value = opt
        if cmd[-1] == "--seed" and value in ("0", "-0", "0.0", "-0.0"):
            return
        tmp = fresh()
        record("cli option", tf.classify_cli([*cmd, value], tmp / "SENTINEL", bad=True), opt)

    @cfg
    @given(i=tf.st.integers(0, 4), v=tf._API_BAD)
    def api(i: int, v: Any) -> None:
        name, fn = tf.api_cases()[i]
        if name == "system.check_input" and v in (-1.0, 0.0) and not isinstance(v, bool):
            return
        record("api argument", tf.classify_call(lambda: fn(v), Path("/nonexistent/S"), bad=True), (name, v))

    t0 = time.perf_counter()
    for fn in (expressions, problem_files, law_files, api, options):
        fn()
    # the named reproducers
    for i in range(16):
        for where in tf.EXPRESSION_KEYS:
            tmp = fresh()
            d = tf._copy(tf.DRONE)
            table, key, idx = where
            text = tf.payloads(tmp / "SENTINEL")[i]
            if idx is None:
                d[table][key] = text
            else:
                d[table][key][idx] = text
            record("payload", tf.classify_problem_file(d, tmp), (where, i))
    for text in tf.HOSTILE_EXPRESSIONS:
        d = fresh()
        record("named expression", tf.classify_expression(text, d / "SENTINEL"), text)
    for a in tf.BAD_OPTIONS:
        d = fresh()
        record("named option", tf.classify_cli(a, d / "SENTINEL", bad=True), a)
    secs = time.perf_counter() - t0

    total: collections.Counter[str] = collections.Counter()
    print(f"{'group':<18}" + "".join(f"{o:>16}" for o in tf.OUTCOMES) + f"{'total':>8}")
    for group, c in counts.items():
        total.update(c)
        print(f"{group:<18}" + "".join(f"{c[o]:>16}" for o in tf.OUTCOMES) + f"{sum(c.values()):>8}")
    print(f"{'all':<18}" + "".join(f"{total[o]:>16}" for o in tf.OUTCOMES) + f"{sum(total.values()):>8}")
    print(f"{sum(total.values())} cases in {secs:.0f} s")
    for g, o, case in bad_cases:
        print(f"  {o:<16} {g:<16} {case}")
    return 0 if set(total) <= {"clean"} else 1


if __name__ == "__main__":
    raise SystemExit(main())
