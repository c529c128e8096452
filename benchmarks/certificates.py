"""Benchmark: SOS annulus Lyapunov certificates — designkit (cvxpy + Clarabel) vs Drake and SumOfSquares.

For each degree d ∈ {2, 4, 6} and a law (default: designkit's recommended law; smooth_step with
``--law smooth_step``):

1. designkit end to end: ``sos_lyapunov(problem, law, degree=d)`` — setup, ρ_out search,
   back-off, levels and the exact rational verification, timed as one figure.
2. The SAME fixed-radius program (ρ_in, ρ_out of designkit's answer, ρ_out = ρ_max when
   infeasible) through each tool: the max-m SDP, then the back-off SDP (m ≥ 0.9 m*, free Gram
   terms ⪰ τI, τ maximized) — designkit/cvxpy+Clarabel, Drake MathematicalProgram + Clarabel,
   Drake + CSDP, SumOfSquares (picos) + cvxopt.  Every tool's Gram matrices are then re-verified
   by the same exact verifier (levels by designkit's small cvxpy programs, timed separately).

One untimed warm-up run (degree 2) precedes the table.  Peers that are not installed are
reported as "not installed" (pip install drake SumOfSquares cvxopt; the ``bench`` extra).
Run:  python benchmarks/certificates.py [--law smooth_step]
[--degrees 2 4 6] [--no-sumofsquares]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import time
from typing import Any

import numpy as np

from designkit.certificates.piecewise import piecewise_field
from designkit.certificates.sos_annulus import (
    _ONE,
    _AnnulusSDP,
    _f,
    assemble_certificate,
    sos_lyapunov,
)
from designkit.problems import drone


def _installed(name: str) -> bool:
    """True when ``name`` can be imported (a broken or hidden install counts as missing)."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _status_ok(s: str) -> bool:
    return s in ("optimal", "optimal_inaccurate", "SolutionFound", "SolutionResult.kSolutionFound")


# ---------------------------------------------------------------------------------------------
# designkit on the fixed program
# ---------------------------------------------------------------------------------------------


def run_designkit_fixed(pf: Any, degree: int, rin: float, rout: float, eps_v: float) -> dict[str, Any]:
    t0 = time.perf_counter()
    sdp = _AnnulusSDP(pf, degree, rin, eps_v)
    t_setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    rec = sdp.solve(rout)
    ok = _status_ok(rec.status) and rec.objective is not None and rec.objective > 1e-7
    out: dict[str, Any] = {"status": rec.status, "m_opt": rec.objective, "setup_s": t_setup,
                           "fallback": rec.fallback}
    if not ok:
        out.update(solve_s=time.perf_counter() - t1, verified=False, note="no positive m")
        return out
    rb = sdp.backoff(0.9 * rec.objective)
    out["solve_s"] = time.perf_counter() - t1
    out["status_backoff"] = rb.status
    out["grams"] = (sdp.grams(), sdp.scalars(), sdp.basis_V, sdp.P.bases, sdp.plan, 0.9 * rec.objective)
    return out


# ---------------------------------------------------------------------------------------------
# Drake
# ---------------------------------------------------------------------------------------------


def _drake_build(pf: Any, ref: _AnnulusSDP, rin: float, rout: float, eps_v: float,
                 backoff_m: float | None) -> tuple[Any, dict[str, Any], Any, dict[str, Any]]:
    from pydrake.solvers import MathematicalProgram
    from pydrake.symbolic import Monomial, Polynomial, Variables

    prog = MathematicalProgram()
    x = prog.NewIndeterminates(2, "x")
    xs = Variables(x)

    def mono(m: tuple[int, int]) -> Any:
        return Monomial(x[0], m[0]) * Monomial(x[1], m[1])

    def fixed(p: dict[tuple[int, int], float]) -> Any:
        return Polynomial({mono(m): float(c) for m, c in p.items() if c != 0.0}) if p else Polynomial(0)

    grams: dict[str, Any] = {}
    taus: dict[str, Any] = {}

    def sos(name: str) -> Any:
        basis = ref.P.bases[name]
        poly, Q = prog.NewSosPolynomial(monomial_basis=np.array([mono(b) for b in basis]))
        grams[name] = Q
        if name.endswith("_0"):  # free term m'(Q + τ_b I)m, as designkit's program
            tb = prog.NewContinuousVariables(1, f"tau_{name}")[0]
            prog.AddLinearConstraint(tb >= 0)
            taus[name] = tb
            poly = poly + Polynomial(tb, xs) * fixed({(2 * b[0], 2 * b[1]): 1.0 for b in basis})
        return poly

    rho2 = fixed({(2, 0): 1.0, (0, 2): 1.0})
    ring_in = rho2 - fixed({_ONE: rin**2})
    ring_out = fixed({_ONE: rout**2}) - rho2
    V = sos("Q_V") + fixed({(2, 0): eps_v, (0, 2): eps_v})
    m = prog.NewContinuousVariables(1, "m")[0]
    scal = {"m": m}
    Vx, Vy = V.Differentiate(x[0]), V.Differentiate(x[1])
    for reg, entry in zip(pf.regions, ref.plan["regions"], strict=True):
        D = fixed(_f(reg.D))
        lhs = -(Vx * fixed(_f(reg.Df[0])) + Vy * fixed(_f(reg.Df[1]))) - Polynomial(m, xs) * D
        if "s_ann" in entry:
            rhs = sos(entry["s0"]) + sos(entry["s_ann"]) * ring_in * ring_out
        else:
            rhs = sos(entry["s0"]) + sos(entry["s_in"]) * ring_in + sos(entry["s_out"]) * ring_out
        for name, g in zip(entry["s_g"], reg.ineqs, strict=True):
            rhs = rhs + sos(name) * fixed(_f(g))
        prog.AddEqualityConstraintBetweenPolynomials(lhs, rhs)
        if entry["den"] is not None:
            de = entry["den"]
            dl = prog.NewContinuousVariables(1, de["delta"])[0]
            scal[de["delta"]] = dl
            d0 = float(_f(reg.D).get(_ONE, 0.0))
            prog.AddLinearConstraint(dl >= (1e-3 * d0 if d0 > 0 else 1e-9))
            rhs_d = sos(de["t0"]) + sos(de["t_out"]) * ring_out
            for name, g in zip(de["t_g"], reg.ineqs, strict=True):
                rhs_d = rhs_d + sos(name) * fixed(_f(g))
            prog.AddEqualityConstraintBetweenPolynomials(D - Polynomial(dl, xs), rhs_d)
    for sgn, tag in ((1.0, "p"), (-1.0, "m")):
        rhs = sos(f"pi{tag}_0") + sos(f"pi{tag}_out") * ring_out
        prog.AddEqualityConstraintBetweenPolynomials(fixed({_ONE: 1.0}) - sgn * Vx, rhs)
    if backoff_m is None:
        prog.AddLinearCost(-m)
    else:
        tau = prog.NewContinuousVariables(1, "tau")[0]
        prog.AddLinearConstraint(m >= backoff_m)
        prog.AddLinearConstraint(tau <= 1.0)
        for tb in taus.values():
            prog.AddLinearConstraint(tb >= tau)
        prog.AddLinearCost(-tau)
    scal["_taus"] = taus
    return prog, grams, m, scal


def run_drake(pf: Any, ref: _AnnulusSDP, rin: float, rout: float, eps_v: float,
              solver: str) -> dict[str, Any]:
    from pydrake.solvers import ClarabelSolver, CsdpSolver

    S = ClarabelSolver() if solver == "clarabel" else CsdpSolver()
    if not S.available():
        return {"status": "not available"}
    t0 = time.perf_counter()
    prog, grams, m, scal = _drake_build(pf, ref, rin, rout, eps_v, None)
    t_setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        res = S.Solve(prog)
    except Exception as exc:  # noqa: BLE001 - a peer failure is a row, not a crash
        return {"status": f"error: {exc}", "setup_s": t_setup, "solve_s": time.perf_counter() - t1}
    t_solve = time.perf_counter() - t1
    st = str(res.get_solution_result()).split(".")[-1]
    out: dict[str, Any] = {"status": st, "setup_s": t_setup, "solve_s": t_solve}
    if not res.is_success():
        out["verified"] = False
        return out
    m_opt = float(res.GetSolution(m))
    out["m_opt"] = m_opt
    if m_opt <= 1e-7:
        out["verified"] = False
        out["note"] = "no positive m"
        return out
    t0 = time.perf_counter()
    prog2, grams2, m2, scal2 = _drake_build(pf, ref, rin, rout, eps_v, 0.9 * m_opt)
    out["setup_s"] += time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        res2 = S.Solve(prog2)
    except Exception as exc:  # noqa: BLE001
        out["status_backoff"] = f"error: {exc}"
        out["verified"] = False
        return out
    out["solve_s"] += time.perf_counter() - t1
    out["status_backoff"] = str(res2.get_solution_result()).split(".")[-1]
    if not res2.is_success():
        out["verified"] = False
        return out
    taus = scal2.pop("_taus")
    G = {n: np.array(res2.GetSolution(Q), dtype=float).reshape(Q.shape) for n, Q in grams2.items()}
    for n, tb in taus.items():
        G[n] = G[n] + float(res2.GetSolution(tb)) * np.eye(G[n].shape[0])
    sc = {n: float(res2.GetSolution(v)) for n, v in scal2.items()}
    out["grams"] = (G, sc, ref.basis_V, ref.P.bases, ref.plan, 0.9 * m_opt)
    return out


# ---------------------------------------------------------------------------------------------
# SumOfSquares (picos + cvxopt)
# ---------------------------------------------------------------------------------------------


def run_sumofsquares(pf: Any, ref: _AnnulusSDP, rin: float, rout: float, eps_v: float) -> dict[str, Any]:
    """Max-m program in SumOfSquares' own modelling (poly_variable + add_sos_constraint)."""
    import sympy as sp
    from SumOfSquares import SOSProblem
    from SumOfSquares.basis import poly_variable

    x, y = sp.symbols("x y")
    t0 = time.perf_counter()
    prob = SOSProblem()

    def fx(p: dict[tuple[int, int], float]) -> Any:
        return sum(float(c) * x**a * y**b for (a, b), c in p.items())

    mult_deg = {n: 2 * max(sum(b) for b in basis) for n, basis in ref.P.bases.items()}
    polys: dict[str, Any] = {}
    consts: dict[str, Any] = {}

    def sos(name: str) -> Any:
        d = mult_deg[name]
        if name == "Q_V":  # V − ε_V ρ² on monomials of degree 1 … d/2 (no constant, no linear terms)
            p = sum(poly_variable(f"{name}_{k}", [x, y], k, hom=True) for k in range(2, d + 1))
        else:
            p = poly_variable(name, [x, y], d)
        polys[name] = p
        consts[name] = prob.add_sos_constraint(p, [x, y], name=name, sparse=(name == "Q_V"))
        return p

    rho2 = x**2 + y**2
    m = sp.Symbol("m")
    V = sos("Q_V") + eps_v * rho2
    Vx, Vy = sp.diff(V, x), sp.diff(V, y)
    deltas = {}
    for reg, entry in zip(pf.regions, ref.plan["regions"], strict=True):
        D = fx(_f(reg.D))
        lhs = -(Vx * fx(_f(reg.Df[0])) + Vy * fx(_f(reg.Df[1]))) - m * D
        if "s_ann" in entry:
            rest = sos(entry["s_ann"]) * (rho2 - rin**2) * (rout**2 - rho2)
        else:
            rest = sos(entry["s_in"]) * (rho2 - rin**2) + sos(entry["s_out"]) * (rout**2 - rho2)
        for name, g in zip(entry["s_g"], reg.ineqs, strict=True):
            rest = rest + sos(name) * fx(_f(g))
        consts[entry["s0"]] = prob.add_sos_constraint(sp.expand(lhs - rest), [x, y], name=entry["s0"])
        if entry["den"] is not None:
            de = entry["den"]
            dl = sp.Symbol(de["delta"])
            deltas[de["delta"]] = dl
            d0 = float(_f(reg.D).get(_ONE, 0.0))
            prob.add_constraint(prob[dl] >= (1e-3 * d0 if d0 > 0 else 1e-9))
            rest = sos(de["t_out"]) * (rout**2 - rho2)
            for name, g in zip(de["t_g"], reg.ineqs, strict=True):
                rest = rest + sos(name) * fx(_f(g))
            consts[de["t0"]] = prob.add_sos_constraint(sp.expand(D - dl - rest), [x, y], name=de["t0"])
    for sgn, tag in ((1.0, "p"), (-1.0, "m")):
        rest = sos(f"pi{tag}_out") * (rout**2 - rho2)
        consts[f"pi{tag}_0"] = prob.add_sos_constraint(sp.expand(1 - sgn * Vx - rest), [x, y],
                                                       name=f"pi{tag}_0")
    prob.set_objective("max", prob[m])
    t_setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        prob.solve(solver="cvxopt")
        status = str(prob.last_solution.claimedStatus) if prob.last_solution is not None else "unknown"
    except Exception as exc:  # noqa: BLE001
        return {"status": f"error: {type(exc).__name__}: {str(exc)[:80]}", "setup_s": t_setup,
                "solve_s": time.perf_counter() - t1, "verified": False}
    out: dict[str, Any] = {"status": status, "setup_s": t_setup, "solve_s": time.perf_counter() - t1}
    try:
        out["m_opt"] = float(prob[m].value)
    except Exception:  # noqa: BLE001
        out["m_opt"] = None
    out["verified"] = None  # its own Gram bases differ; see the note printed with the table
    return out


# ---------------------------------------------------------------------------------------------


def verify_grams(law: Any, pf: Any, degree: int, rin: float, rout: float, eps_v: float,
                 payload: tuple[Any, ...]) -> tuple[bool, float, float | None, str]:
    """Levels + exact verification of a tool's Gram matrices (designkit's verifier for everyone)."""
    G, sc, basis_V, bases, plan, m_target = payload
    t0 = time.perf_counter()
    cert = assemble_certificate(law, pf, basis_V, bases, plan, G, sc, degree, rin, rout, m_target, 0.9,
                                eps_v, [], t0)
    if cert.status in ("solver_error", "failed"):
        return False, time.perf_counter() - t0, None, cert.message
    v = cert.verify()
    return v.verified, time.perf_counter() - t0, v.margin, v.message[:70]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--law", default="recommended", help="recommended (default) or smooth_step")
    ap.add_argument("--degrees", type=int, nargs="+", default=[2, 4, 6])
    ap.add_argument("--no-sumofsquares", action="store_true", help="skip the (slow) SumOfSquares peer")
    args = ap.parse_args()
    p = drone(1.0)
    if args.law == "smooth_step":
        from designkit.feedback import smooth_step_law

        law, law_note = smooth_step_law(p), "smooth_step_law (designkit baseline)"
    else:
        try:
            from designkit.feedback import recommended_law

            law, law_note = recommended_law(p), "recommended_law (synthesized C² structured law)"
        except Exception as exc:  # noqa: BLE001
            from designkit.feedback import smooth_step_law

            law, law_note = smooth_step_law(p), f"smooth_step_law (recommended not available: {exc})"
    have_drake = _installed("pydrake")
    have_sos = _installed("SumOfSquares") and _installed("cvxopt") and _installed("picos")
    print(f"law: {law_note}; drone u_max = 1; annulus ρ ∈ [r/4, ρ_out], ρ_max = 4r")
    print(f"peers: Drake {'installed' if have_drake else 'not installed'}; SumOfSquares+cvxopt "
          f"{'installed' if have_sos else 'not installed'}")
    # warm-up (untimed): imports, cvxpy's first canonicalization, sympy caches
    sos_lyapunov(p, law, degree=2)
    rows = []
    cpu: dict[tuple[int, str], float] = {}
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores "
          "(wall times scale with the load; cpu= is this process's CPU time)")
    for d in args.degrees:
        t0, c0 = time.perf_counter(), time.process_time()
        cert = sos_lyapunov(p, law, degree=d)
        v = cert.data.get("verdict") or cert.verify()
        t_total = time.perf_counter() - t0
        cpu[(d, "e2e")] = time.process_time() - c0
        fails = sum(1 for s in cert.data.get("solves", []) if s["status"] not in ("optimal",))
        fallbacks = sum(1 for s in cert.data.get("solves", []) if s.get("fallback"))
        rows.append((d, "designkit end-to-end (search+backoff+levels+verify)", cert.status, t_total,
                     None, None, v.verified, cert.m, f"ρ_out={cert.data.get('rho_out', float('nan')):.3g} "
                     f"solves={len(cert.data.get('solves', []))} non-optimal={fails} fallbacks={fallbacks} "
                     f"cpu={cpu[(d, 'e2e')]:.2f}s"))
        rin = float(cert.data.get("rho_in", 0.25))
        rout = float(cert.data.get("rho_out", 4.0))
        eps_v = 0.01 / max(1.0, 4.0)
        pf = piecewise_field(p, law)
        ref = _AnnulusSDP(pf, d, rin, eps_v)
        args_ = (pf, ref, rin, rout, eps_v)
        tools: list[tuple[str, Any, tuple[Any, ...]]] = [
            ("designkit cvxpy+Clarabel (fixed ρ)", lambda a: run_designkit_fixed(a[0], a[1].degree, *a[2:]),
             args_)]
        if have_drake:
            tools.append(("Drake + Clarabel (fixed ρ)", lambda a: run_drake(*a, "clarabel"), args_))
            tools.append(("Drake + CSDP (fixed ρ)", lambda a: run_drake(*a, "csdp"), args_))
        else:
            rows.append((d, "Drake", "not installed", None, None, None, None, None, ""))
        if have_sos and not args.no_sumofsquares:
            tools.append(("SumOfSquares + cvxopt (fixed ρ, max-m only)", lambda a: run_sumofsquares(*a),
                          args_))
        elif not have_sos:
            rows.append((d, "SumOfSquares", "not installed", None, None, None, None, None, ""))
        for name, fn, a in tools:
            c0 = time.process_time()
            try:
                r = fn(a)
            except Exception as exc:  # noqa: BLE001 - a crashing peer is a row
                r = {"status": f"error: {type(exc).__name__}: {str(exc)[:60]}"}
            ver, t_ver, note = r.get("verified"), 0.0, r.get("note", "")
            if "grams" in r:
                ver, t_ver, _margin, msg = verify_grams(law, pf, d, rin, rout, eps_v, r["grams"])
                note = msg
            total = sum(r.get(k, 0.0) or 0.0 for k in ("setup_s", "solve_s")) + t_ver
            cpu[(d, name)] = time.process_time() - c0
            st = r.get("status", "?") + (f"/{r['status_backoff']}" if "status_backoff" in r else "")
            rows.append((d, name, st, total, r.get("setup_s"), r.get("solve_s"), ver, r.get("m_opt"),
                         f"cpu={cpu[(d, name)]:.2f}s levels+verify {t_ver:.2f}s {note}".strip()))
    hdr = f"{'deg':>3}  {'tool':<52} {'status':<32} {'total s':>8} {'setup s':>8} {'solve s':>8} " \
          f"{'verified':>8} {'m':>10}  notes"
    print(hdr)
    print("-" * len(hdr))

    def f(v: Any, w: int, p: str = ".3f") -> str:
        return f"{v:>{w}{p}}" if isinstance(v, float) else f"{str(v):>{w}}"

    for d, name, st, tot, su, so, ver, m, note in rows:
        print(f"{d:>3}  {name:<52} {str(st)[:32]:<32} {f(tot, 8)} {f(su, 8)} {f(so, 8)} {str(ver):>8} "
              f"{f(m, 10, '.3g')}  {note}")
    # target line
    by = {(d, n): tot for d, n, _s, tot, *_ in rows}
    for d in args.degrees:
        ours = by.get((d, "designkit end-to-end (search+backoff+levels+verify)"))
        fixed = by.get((d, "designkit cvxpy+Clarabel (fixed ρ)"))
        dk = by.get((d, "Drake + Clarabel (fixed ρ)"))
        if dk and fixed and ours:
            cf, cd = cpu[(d, "designkit cvxpy+Clarabel (fixed ρ)")], cpu[(d, "Drake + Clarabel (fixed ρ)")]
            print(f"degree {d}: designkit end-to-end {ours:.2f} s wall / {cpu[(d, 'e2e')]:.2f} s cpu "
                  f"(target < 2 s); same fixed program: designkit {fixed:.2f} s vs Drake+Clarabel {dk:.2f} s "
                  f"→ ratio {fixed / dk:.2f} (cpu {cf:.2f} vs {cd:.2f} → {cf / cd:.2f})")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    print("SumOfSquares builds its own Gram bases (full bases for the multipliers), so its solution is "
          "not fed to designkit's exact verifier; its status and m are shown.")


if __name__ == "__main__":
    main()
