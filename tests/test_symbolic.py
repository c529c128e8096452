"""The paper's identities against independent computations.

The general machinery is :mod:`designkit.symbolic.identities` (``gen``, any system or model);
the drone's catalogue of the paper's claims is :mod:`designkit.problems.drone_identities`
(``ids``).

Each identity is re-derived by another route: numeric evaluation at random points, finite
differences, numerical integration, or a direct hand-derivation of the same mathematics.  The
values compared with are the paper's statements, never the code's own output.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from designkit.observers.constant_gain import ConstantGainObserver
from designkit.problems import drone, load_problem
from designkit.problems import drone_identities as ids
from designkit.problems.drone import drone_derivation, drone_original_model
from designkit.symbolic import identities as gen
from designkit.symbolic import moving_frame_reduction
from designkit.systems import StateAffineSystem, SymbolicModel

EXAMPLE_TOML = str(Path(__file__).resolve().parents[1] / "examples" / "custom_system.toml")
RNG = np.random.default_rng(12345)

# the paper's printed matrices of (5) (Section 2.1): the statement under test
A_PAPER = np.array([[0, 2, 0], [0, 0, 0], [0, 0, 0]], float)
B_PAPER = np.array([[0, 0, 0], [0, 0, 1], [0, -1, 0]], float)
b_PAPER = np.array([0, 1, 0], float)
C_PAPER = np.array([[1, 0, 0]], float)


def test_every_identity_holds_for_the_drone():
    results = ids.all_identities()
    assert [r.name for r in results if not r.holds] == []
    assert len({r.name for r in results}) == len(results) == 12


def test_drone_matrices_are_the_papers():
    p = drone(1.0)
    np.testing.assert_array_equal(p.system.A, A_PAPER)
    np.testing.assert_array_equal(p.system.B, B_PAPER)
    np.testing.assert_array_equal(p.system.b, b_PAPER)
    np.testing.assert_array_equal(p.system.C, C_PAPER)


def test_moving_frame_numerically_along_a_trajectory_of_1():
    """Integrate (1), rotate by (3), and compare d/dt(x̃, ỹ) (finite differences) with (4)."""
    u_of_t = lambda t: 0.8 * math.sin(1.3 * t) + 0.1  # noqa: E731
    sol = solve_ivp(lambda t, s: [math.cos(s[2]), math.sin(s[2]), u_of_t(t)], (0, 4), [0.3, -1.2, 0.7],
                    method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    for t in (0.5, 1.7, 3.1):
        h = 1e-4
        def frame(tt):
            x, y, th = sol.sol(tt)
            return np.array([x * math.cos(th) + y * math.sin(th), -x * math.sin(th) + y * math.cos(th)])
        d = (frame(t + h) - frame(t - h)) / (2 * h)
        xt, yt = frame(t)
        u = u_of_t(t)
        np.testing.assert_allclose(d, [u * yt + 1, -u * xt], atol=1e-6)
        x, y, _ = sol.sol(t)
        assert abs(x * x + y * y - (xt * xt + yt * yt)) < 1e-10


def test_moving_frame_rejects_a_non_rotation_invariant_model():
    x, y, th = sp.symbols("x y theta", real=True)
    m = SymbolicModel(states=(x, y, th), drift=sp.Matrix([sp.cos(th) + 1, sp.sin(th), 0]),
                      control_field=sp.Matrix([0, 0, 1]), output=x**2 + y**2)
    with pytest.raises(ValueError, match="not invariant under rotation"):
        moving_frame_reduction(m)


def test_identity_10_numerically_for_random_u_alpha_eps():
    """ε'(A + uB − KC)ε = −α ε₁² with K' = (α, 2, 0) at random points (paper's matrices)."""
    for _ in range(200):
        a = RNG.uniform(0.01, 50)
        u = RNG.uniform(-5, 5)
        e = RNG.normal(size=3)
        K = np.array([[a], [2.0], [0.0]])
        M = A_PAPER + u * B_PAPER - K @ C_PAPER
        assert abs(e @ M @ e + a * e[0] ** 2) < 1e-9 * (1 + a) * (1 + e @ e)


def test_identity_10_fails_when_it_should():
    """A non-skew B breaks (10): the identity reports holds=False with a nonzero residual."""
    sysm = StateAffineSystem(A=A_PAPER, B=[[0, 0, 0], [0, 0, 1], [0, 1, 0]], b=b_PAPER, C=C_PAPER,
                             u_min=-1, u_max=1)
    r = gen.lyapunov_identity(sysm)
    assert not r.holds
    e2, e3 = sp.symbols("epsilon2 epsilon3", real=True)
    u = sp.Symbol("u", real=True)
    assert sp.expand(r.residual - 2 * u * e2 * e3) == 0  # ε'uBε = 2u ε₂ε₃ for this B


def test_kc_identity_against_numpy_gain():
    observer = ConstantGainObserver.paper(drone(1.0).system)
    for a in (0.1, 1.0, 30.0):
        K = observer.at(a)
        np.testing.assert_allclose(K.reshape(-1), [a, 2.0, 0.0])
        e11 = np.zeros((3, 3))
        e11[0, 0] = 1
        np.testing.assert_allclose(K @ C_PAPER, A_PAPER.T + a * e11)
    assert ids.kc_identity().holds


def test_error_dynamics_8_against_numerical_difference_of_7():
    """Evaluate (7) at random points of ℝ³ × 𝒵 and compare d/dt(ẑ − z, ẑ₂, ẑ₃) with (8)."""
    K_of = lambda a: np.array([a, 2.0, 0.0])  # noqa: E731
    for _ in range(50):
        a, u = RNG.uniform(0.1, 20), RNG.uniform(-2, 2)
        zh = RNG.normal(size=3) * 3
        z2, z3 = RNG.normal(size=2) * 3
        z = np.array([z2**2 + z3**2, z2, z3])
        K = K_of(a)
        zh_dot = A_PAPER @ zh + u * B_PAPER @ zh + b_PAPER - K * (C_PAPER @ (zh - z))
        z_dot = A_PAPER @ z + u * B_PAPER @ z + b_PAPER
        eps = zh - z
        M = A_PAPER + u * B_PAPER - np.outer(K, C_PAPER[0])
        np.testing.assert_allclose(zh_dot - z_dot, M @ eps, atol=1e-10)
        np.testing.assert_allclose(zh_dot[1:], [zh[2] * u + 1 - 2 * eps[0], -zh[1] * u], atol=1e-10)
        # z stays on 𝒵: d/dt (z₁ − z₂² − z₃²) = 0
        assert abs(z_dot[0] - 2 * z2 * z_dot[1] - 2 * z3 * z_dot[2]) < 1e-10
    assert ids.error_dynamics_identity().holds


def test_target_equilibrium_numerically():
    for um in (0.5, 1.0, 4.0):
        r = 1 / um
        f = lambda z, um=um: A_PAPER @ z + um * B_PAPER @ z + b_PAPER  # noqa: E731
        np.testing.assert_allclose(f(np.array([r * r, 0.0, -r])), 0.0, atol=1e-15)
        # the paper's printed z* is not an equilibrium: (5) there is (−2r, 1, 1)
        np.testing.assert_allclose(f(np.array([r * r, -r, 0.0])), [-2 * r, 1.0, 1.0])
    r = ids.target_equilibrium()
    assert r.holds and len(r.lhs) == 1


def test_observability_determinant_against_numeric_rank():
    """det O = 4u: numerical rank 3 at u = ±u_max for many α, rank 2 at u = 0."""
    e11 = np.zeros((3, 3))
    e11[0, 0] = 1
    det_expr = ids.observability_identity().lhs
    u, a = sp.Symbol("u", real=True), sp.Symbol("alpha", positive=True)
    for alpha in (1e-3, 0.5, 7.0, 300.0):
        for um in (0.2, 1.0, 3.0):
            for uu in (um, -um, 0.0):
                M = A_PAPER - A_PAPER.T + uu * B_PAPER - alpha * e11
                O = np.vstack([C_PAPER, C_PAPER @ M, C_PAPER @ M @ M])
                assert math.isclose(np.linalg.det(O), 4 * uu, abs_tol=1e-9 * (1 + alpha**2))
                assert float(det_expr.subs({u: uu, a: alpha})) == pytest.approx(np.linalg.det(O), abs=1e-6)
                assert np.linalg.matrix_rank(O) == (3 if uu != 0 else 2)


def test_rotational_symmetry_on_integrated_trajectories():
    """Rotated initial states with the same input give the same output x² + y² (numerically)."""
    u_of_t = lambda t: math.tanh(math.sin(2 * t))  # noqa: E731
    rhs = lambda t, s: [math.cos(s[2]), math.sin(s[2]), u_of_t(t)]  # noqa: E731
    x0 = np.array([1.0, 2.0, 0.3])
    ts = np.linspace(0, 5, 51)
    base = solve_ivp(rhs, (0, 5), x0, t_eval=ts, method="DOP853", rtol=1e-12, atol=1e-12).y
    for th0 in (0.4, 2.0, -1.1):
        c, s = math.cos(th0), math.sin(th0)
        rot0 = [c * x0[0] - s * x0[1], s * x0[0] + c * x0[1], x0[2] + th0]
        other = solve_ivp(rhs, (0, 5), rot0, t_eval=ts, method="DOP853", rtol=1e-12, atol=1e-12).y
        np.testing.assert_allclose(other[0] ** 2 + other[1] ** 2, base[0] ** 2 + base[1] ** 2, atol=1e-8)
        # and the trajectory is the rotated one
        np.testing.assert_allclose(other[0], c * base[0] - s * base[1], atol=1e-8)
    assert ids.rotational_symmetry().holds


def test_rotational_symmetry_fails_for_a_non_invariant_output():
    x, y, th = sp.symbols("x y theta", real=True)
    m = SymbolicModel(states=(x, y, th), drift=sp.Matrix([sp.cos(th), sp.sin(th), 0]),
                      control_field=sp.Matrix([0, 0, 1]), output=x**2)
    assert not ids.rotational_symmetry(m).holds


def test_reflection_outputs_coincide_at_u0_and_differ_for_u_nonzero():
    """Integrate (4) from (x̃₀, ±ỹ₀): same output at u = 0, different outputs at u = 0.7."""
    def out(y0, u):
        sol = solve_ivp(lambda t, s: [u * s[1] + 1, -u * s[0]], (0, 3), [0.5, y0],
                        t_eval=np.linspace(0, 3, 31), method="DOP853", rtol=1e-12, atol=1e-12)
        return sol.y[0] ** 2 + sol.y[1] ** 2
    np.testing.assert_allclose(out(1.5, 0.0), out(-1.5, 0.0), atol=1e-10)
    assert np.max(np.abs(out(1.5, 0.7) - out(-1.5, 0.7))) > 0.1
    r = ids.reflection_symmetry()
    assert r.holds
    t, x0, y0 = sp.Symbol("t", nonnegative=True), *sp.symbols("xt_0 yt_0", real=True)
    assert sp.expand(dict(r.steps)["output at u = 0 from (x̃₀, ỹ₀)"] - ((x0 + t) ** 2 + y0**2)) == 0


def test_lemma1_closed_form_against_numerical_integration():
    """ε̇₁ = −αε₁ + 2ε₂ with a given ε₂(t): the variation-of-constants formula (quadrature) matches
    the ODE solution, and the bound holds with |ε₂| ≤ ‖ε(0)‖."""
    from scipy.integrate import quad

    alpha, e10, n0 = 3.0, 0.7, 1.5
    e2 = lambda s: n0 * math.cos(2.3 * s)  # |ε₂| ≤ ‖ε(0)‖  # noqa: E731
    sol = solve_ivp(lambda t, w: [-alpha * w[0] + 2 * e2(t)], (0, 4), [e10], dense_output=True,
                    method="DOP853", rtol=1e-12, atol=1e-13)
    for t in (0.1, 1.0, 3.5):
        integrand = lambda s, t=t: math.exp(-alpha * (t - s)) * e2(s)  # noqa: E731
        formula = math.exp(-alpha * t) * e10 + 2 * quad(integrand, 0, t, epsabs=1e-13)[0]
        assert formula == pytest.approx(sol.sol(t)[0], abs=1e-9)
        bound = math.exp(-alpha * t) * abs(e10) + 2 * n0 * (1 - math.exp(-alpha * t)) / alpha
        assert abs(formula) <= bound
    assert ids.lemma1_bound().holds


@pytest.mark.parametrize("psi, tau, eta", [(10.0, 1.0, 0.1), (1.0, 0.01, 0.5), (0.2, 5.0, 1.0)])
def test_lemma1_alpha_tau_gives_the_bound(psi, tau, eta):
    a_tau = ids.lemma1_alpha_tau(psi, tau, eta)
    for a in (a_tau * 1.0001 + 1e-9, 2 * a_tau + 1, 10 * a_tau + 5):
        for t in (tau * 1.0001, 2 * tau, 10 * tau):
            worst = math.exp(-a * t) * psi + 2 * psi * (1 - math.exp(-a * t)) / a
            assert worst < eta


@pytest.mark.parametrize("bad", [dict(psi=0.0), dict(tau=-1.0), dict(eta=math.nan)])
def test_lemma1_alpha_tau_rejects_bad_input(bad):
    args = dict(psi=1.0, tau=1.0, eta=0.1) | bad
    with pytest.raises(ValueError, match=next(iter(bad))):
        ids.lemma1_alpha_tau(**args)


def test_embedding_equivalence_T_is_a_sign_change():
    """z⁽¹⁾ from (1) equals T z with T = diag(1, 1, −1) (x sin θ − y cos θ = −ỹ)."""
    r = ids.embedding_equivalence()
    assert r.holds
    T = dict(r.steps)["T"]
    # independent: evaluate both coordinate maps at random points and solve for T by least squares
    _, reduced, emb4 = drone_derivation()
    orig = drone_original_model()
    e1 = __import__("designkit.symbolic", fromlist=["embed"]).embed(
        orig.drift, orig.control_field, orig.output, orig.states)
    f1 = sp.lambdify(orig.states, list(e1.coordinates))
    f4 = sp.lambdify(reduced.states, list(emb4.coordinates))
    Z1, Z4 = [], []
    for _ in range(10):
        x, y, th = RNG.normal(size=3)
        Z1.append(f1(x, y, th))
        Z4.append(f4(x * math.cos(th) + y * math.sin(th), -x * math.sin(th) + y * math.cos(th)))
    T_ls = np.linalg.lstsq(np.array(Z4), np.array(Z1), rcond=None)[0].T
    np.testing.assert_allclose(np.array(T.tolist(), float), T_ls, atol=1e-10)


def test_manifold_invariance_detects_a_non_invariant_relation():
    sysm = StateAffineSystem(A=A_PAPER, B=B_PAPER, b=b_PAPER, C=C_PAPER, u_min=-1, u_max=1,
                             relations=[sp.Symbol("z1", real=True) - sp.Symbol("z2", real=True) ** 2])
    assert not gen.manifold_invariance(sysm).holds
    assert ids.manifold_invariance(drone(2.0)).holds


def test_identity_to_dict_is_json_ready():
    import json

    for r in ids.all_identities():
        d = r.to_dict()
        json.dumps(d)
        assert d["holds"] is True and d["name"] == r.name


def test_exact_system_rejects_bad_source():
    with pytest.raises(ValueError, match="source must be"):
        gen.exact_system("drone")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="source must be"):  # no implicit drone any more
        gen.exact_system(None)  # type: ignore[arg-type]


def _random_system(seed: int) -> StateAffineSystem:
    rng = np.random.default_rng(seed)
    n, p = 4, 2
    return StateAffineSystem(A=rng.integers(-3, 4, (n, n)), B=rng.integers(-3, 4, (n, n)),
                             b=rng.integers(-3, 4, n), C=rng.integers(-3, 4, (p, n)), u_min=-1, u_max=1)


@pytest.mark.parametrize("which", ["drone", "example", "random0", "random1"])
def test_exact_gain_family_equals_the_numeric_observer(which):
    """gen.gain_family (sympy, exact) and ConstantGainObserver.paper (numpy) are the same K₀, K₁.

    Two independent implementations of K(α) = (αI + A')C': exact rationals against floats, at
    α symbolic and at several numeric α; for the drone also against the paper's K' = (α, 2, 0).
    """
    system = {"drone": lambda: drone(1.0).system,
              "example": lambda: load_problem(EXAMPLE_TOML).system,
              "random0": lambda: _random_system(0), "random1": lambda: _random_system(1)}[which]()
    K0, K1 = gen.gain_family(system)
    obs = ConstantGainObserver.paper(system)
    assert K0.shape == obs.K0.shape and K1.shape == obs.K1.shape
    np.testing.assert_allclose(np.array(K0, dtype=float), obs.K0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(K1, dtype=float), obs.K1, rtol=0, atol=1e-12)
    for a in (0.5, 3.0, 17.25):
        K = gen.observer_gain(system, sp.nsimplify(a))
        np.testing.assert_allclose(np.array(K, dtype=float), obs.at(a), rtol=0, atol=1e-12)
    if which == "drone":
        assert sp.simplify(gen.observer_gain(system) - ids.paper_printed_gain()) == sp.zeros(3, 1)


def _designkit_imports(path: Path) -> set[str]:
    import ast

    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("designkit"):
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("designkit"))
    return out


BASE = ("designkit.systems", "designkit.claims", "designkit.sections", "designkit.expressions",
        "designkit.limits")


@pytest.mark.parametrize("subpackage, allowed, skip", [
    # report.py and loop.py are stage hand-offs that move up (to designkit/report/sections/ and
    # designkit/analysis/); they are not part of these layers
    ("symbolic", ("designkit.symbolic",), {"report.py"}),
    ("problems", ("designkit.problems", "designkit.symbolic"), set()),
    ("observability", ("designkit.observability", "designkit.problems", "designkit.symbolic"),
     {"report.py", "loop.py"}),
])
def test_lower_layers_import_only_downwards(subpackage, allowed, skip):
    """symbolic ← problems ← observability: each imports only itself, lower layers and the base.

    Module-level and function-local imports alike (read from the source with ``ast``); in
    particular symbolic/ imports nothing from problems/ (the drone's identities live in
    problems/drone_identities.py), and observability/ nothing from observers/ or simulation/.
    """
    root = Path(__file__).resolve().parents[1] / "designkit" / subpackage
    bad = {}
    for f in sorted(root.glob("*.py")):
        if f.name in skip:
            continue
        up = {m for m in _designkit_imports(f)
              if not any(m == a or m.startswith(a + ".") for a in (*allowed, *BASE))}
        if up:
            bad[f.name] = sorted(up)
    assert bad == {}


def test_drone_is_cached_and_independent_between_calls():
    from designkit.problems.drone import _cached_drone_derivation

    drone(1.0)
    misses = _cached_drone_derivation.cache_info().misses
    for um in (0.5, 1.5, 2.5, 3.5):
        p = drone(um)
        assert p.system.u_max == um and p.r == pytest.approx(1 / um)
        assert p.system.u_min == -um
    assert _cached_drone_derivation.cache_info().misses == misses  # derivation not redone
    p1, p2 = drone(1.0), drone(1.0)
    p1.reduced.drift[0] = 99  # mutating one problem's model must not alter another's
    assert p2.reduced.drift[0] == 1 and drone(1.0).reduced.drift[0] == 1


def test_symmetry_functions_reject_bad_indices():
    with pytest.raises(ValueError, match="three distinct state indices"):
        ids.rotational_symmetry(position=(0, 0))
    with pytest.raises(ValueError, match="reflected must be a state index"):
        ids.reflection_symmetry(reflected=5)
    s1, s2 = sp.symbols("s1 s2", real=True)
    planar = SymbolicModel(states=(s1, s2), drift=sp.Matrix([1, 0]), control_field=sp.Matrix([0, 1]),
                           output=s1)
    with pytest.raises(ValueError, match="three distinct state indices"):
        moving_frame_reduction(planar)


def test_custom_example_observability_determinant_is_576_u8():
    """The example file's comment: det obsv(C, A + uB) = 576 u⁸ (numerically, at several u)."""
    from designkit.problems import load_problem

    s = load_problem(EXAMPLE_TOML).system
    for u in (-1.0, -0.3, 0.5, 1.0):
        M = s.A + u * s.B
        O = np.vstack([s.C @ np.linalg.matrix_power(M, k) for k in range(5)])
        assert np.linalg.det(O) == pytest.approx(576 * u**8, rel=1e-9)
