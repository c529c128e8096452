"""Property tests: every embedding designkit produces satisfies (5) at random states and inputs.

For z = φ(x) returned by :func:`designkit.symbolic.embed`, the time derivative along
ẋ = f₀(x) + u f₁(x) is computed independently of A, B, b — as a complex-step directional
derivative of the lambdified φ, Im φ(x + i h f(x, u)) / h, exact to rounding for analytic φ — and
compared with A z + u B z + b; the output h(x) is compared with C z, and the relations must vanish
at z.  Systems: the drone via (4) and via (1), and three non-drone systems; plus systems whose
span does not close (EmbeddingError showing the span) and malformed input.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from designkit.problems import load_problem
from designkit.problems.drone import drone_derivation, drone_original_model
from designkit.symbolic import EmbeddingError, embed

EXAMPLE_TOML = str(Path(__file__).resolve().parents[1] / "examples" / "custom_system.toml")

x, y, th = sp.symbols("x y theta", real=True)
xt, yt = sp.symbols("xt yt", real=True)
x1, x2 = sp.symbols("x1 x2", real=True)


def _drone_4():
    _, red, _ = drone_derivation()
    return red.drift, red.control_field, red.output, red.states


def _drone_1():
    m = drone_original_model()
    return m.drift, m.control_field, m.output, m.states


SYSTEMS = {
    "drone via (4)": _drone_4,
    "drone via (1)": _drone_1,
    # bilinear oscillator lifted to quadratic monomials: ẋ₁ = x₂, ẋ₂ = u x₁, h = x₁²
    "quadratic lift": lambda: (sp.Matrix([x2, 0]), sp.Matrix([0, x1]), x1**2, (x1, x2)),
    # unicycle measuring its abscissa: span {x, cos θ, sin θ}
    "unicycle, output x": lambda: (sp.Matrix([sp.cos(th), sp.sin(th), 0]), sp.Matrix([0, 0, 1]), x,
                                   (x, y, th)),
    # moving-frame vehicle (4) with an elliptic range h = x̃² + 2ỹ²: dimension 5
    "elliptic range": lambda: (sp.Matrix([1, 0]), sp.Matrix([yt, -xt]), xt**2 + 2 * yt**2, (xt, yt)),
    # two outputs: the drone measuring ρ² and its heading-free abscissa x̃
    "two outputs": lambda: (sp.Matrix([1, 0]), sp.Matrix([yt, -xt]), [xt**2 + yt**2, xt], (xt, yt)),
}

EXPECTED_DIM = {"drone via (4)": 3, "drone via (1)": 3, "quadratic lift": 3, "unicycle, output x": 3,
                "elliptic range": 5, "two outputs": 3}


@functools.cache
def _embedded(name: str):
    f0, f1, h, states = SYSTEMS[name]()
    emb = embed(f0, f1, h, states)
    hs = list(h) if isinstance(h, (list, tuple)) else [h]
    mods = ["numpy"]
    phi = sp.lambdify(states, list(emb.coordinates), mods)
    f0n = sp.lambdify(states, list(f0), mods)
    f1n = sp.lambdify(states, list(f1), mods)
    hn = sp.lambdify(states, hs, mods)
    return emb, phi, f0n, f1n, hn, len(states)


state_values = st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=3, max_size=3)
inputs = st.floats(-2.0, 2.0, allow_nan=False)


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_embedding_dimension(name):
    emb = _embedded(name)[0]
    assert emb.system.n == EXPECTED_DIM[name]
    assert emb.coordinates.shape == (EXPECTED_DIM[name], 1)


@pytest.mark.parametrize("name", list(SYSTEMS))
@settings(max_examples=40, deadline=None)
@given(xs=state_values, u=inputs)
def test_embedding_identity_at_random_states(name, xs, u):
    emb, phi, f0n, f1n, hn, d = _embedded(name)
    xv = np.array(xs[:d])
    sysm = emb.system
    z = np.array([float(v) for v in phi(*xv)])
    f = np.array([float(v) for v in f0n(*xv)]) + u * np.array([float(v) for v in f1n(*xv)])
    h = 1e-30
    dz = np.array([complex(v).imag for v in phi(*(xv + 1j * h * f))]) / h
    rhs = sysm.A @ z + u * (sysm.B @ z) + sysm.b
    scale = 1.0 + np.max(np.abs(z)) * (1.0 + abs(u))
    np.testing.assert_allclose(dz, rhs, atol=1e-11 * scale)
    np.testing.assert_allclose(sysm.C @ z, [float(v) for v in hn(*xv)], atol=1e-11 * scale)
    if sysm.relations:
        assert np.max(np.abs(sysm.relation_residuals(z))) < 1e-9 * scale**4


def test_drone_embeddings_are_the_papers_and_relations_are_the_manifold():
    emb4 = _embedded("drone via (4)")[0]
    assert emb4.system.A.tolist() == [[0, 2, 0], [0, 0, 0], [0, 0, 0]]
    assert emb4.system.B.tolist() == [[0, 0, 0], [0, 0, 1], [0, -1, 0]]
    z1, z2, z3 = emb4.system.symbols
    assert [sp.expand(r) for r in emb4.relations] == [z1 - z2**2 - z3**2]
    emb1 = _embedded("drone via (1)")[0]
    assert sp.expand(emb1.coordinates[0] - (x**2 + y**2)) == 0
    assert [sp.expand(r) for r in emb1.relations] == [z1 - z2**2 - z3**2]


def test_unicycle_relation_is_the_circle():
    emb = _embedded("unicycle, output x")[0]
    z1, z2, z3 = emb.system.symbols
    assert [sp.expand(r) for r in emb.relations] == [z2**2 + z3**2 - 1]


def test_identity_residuals_vanish_symbolically():
    for name in SYSTEMS:
        r_f, r_h = _embedded(name)[0].identity_residuals()
        assert all(e == 0 for e in r_f) and all(e == 0 for e in r_h), name


def test_span_that_does_not_close_raises_with_the_span():
    s = sp.Symbol("s", real=True)
    with pytest.raises(EmbeddingError, match="did not close within max_dim=4") as info:
        embed(sp.Matrix([s**2]), sp.Matrix([0]), s, (s,), max_dim=4)
    span = info.value.span
    assert len(span) == 5
    # the span reached is s, s², …, s⁵ (L_{f₀}ⁿ s = n! sⁿ⁺¹ normalized to monic)
    assert [sp.expand(e) for e in span] == [s**k for k in range(1, 6)]


def test_trig_span_that_does_not_close():
    # ẋ = sin(x) x: derivatives of h = x grow in degree
    s = sp.Symbol("s", real=True)
    with pytest.raises(EmbeddingError, match="span reached"):
        embed(sp.Matrix([s * sp.sin(s)]), sp.Matrix([0]), s, (s,), max_dim=5)


def test_input_dependent_constant_is_the_input_vector():
    # ṡ = u, y = s: L_{f₁} s = 1 is the input vector b_u of ż = A z + u (B z + b_u) + b
    s = sp.Symbol("s", real=True)
    emb = embed(sp.Matrix([0]), sp.Matrix([1]), s, (s,))
    assert emb.system.n == 1 and emb.b_u == sp.ImmutableMatrix([[1]])
    assert emb.system.b_u.tolist() == [1.0] and emb.B_exact == sp.ImmutableMatrix([[0]])


@pytest.mark.parametrize(
    "args, fragment",
    [
        ((sp.Matrix([sp.Symbol("a") * x1, 0]), sp.Matrix([0, x1]), x1**2, (x1, x2)), "not states"),
        ((sp.Matrix([x2]), sp.Matrix([0, x1]), x1, (x1, x2)), "column vectors of length 2"),
        ((sp.Matrix([x2, 0]), sp.Matrix([0, x1]), [], (x1, x2)), "at least one"),
        ((sp.Matrix([x2, 0]), sp.Matrix([0, x1]), x1, ("x1", "x2")), "sympy Symbols"),
    ],
)
def test_embed_rejects_malformed_input(args, fragment):
    with pytest.raises(ValueError, match=fragment):
        embed(*args)


def test_non_polynomial_field_is_a_clear_error():
    with pytest.raises(EmbeddingError, match="not a polynomial"):
        embed(sp.Matrix([sp.exp(x1), 0]), sp.Matrix([0, x1]), x1, (x1, x2))


def test_example_toml_problem_embeds_the_same_system():
    p = load_problem(EXAMPLE_TOML)
    emb = _embedded("elliptic range")[0]
    np.testing.assert_array_equal(p.system.A, emb.system.A)
    np.testing.assert_array_equal(p.system.B, emb.system.B)
    np.testing.assert_array_equal(p.system.b, emb.system.b)
    assert all(sp.expand(a - b) == 0 for a, b in zip(p.coordinates, emb.coordinates, strict=True))


def test_change_coordinates_maps_the_embedding_of_1_to_the_papers():
    emb1 = _embedded("drone via (1)")[0]
    paper = emb1.change_coordinates([[1, 0, 0], [0, 1, 0], [0, 0, -1]])
    assert paper.system.A.tolist() == [[0, 2, 0], [0, 0, 0], [0, 0, 0]]
    assert paper.system.B.tolist() == [[0, 0, 0], [0, 0, 1], [0, -1, 0]]
    assert paper.system.b.tolist() == [0, 1, 0] and paper.system.C.tolist() == [[1, 0, 0]]
    # z'(x, y, θ) = (x² + y², x̃, ỹ) with (x̃, ỹ) the frame (3)
    frame = [x**2 + y**2, x * sp.cos(th) + y * sp.sin(th), -x * sp.sin(th) + y * sp.cos(th)]
    assert all(sp.simplify(a - b) == 0 for a, b in zip(paper.coordinates, frame, strict=True))


@settings(max_examples=15, deadline=None)
@given(entries=st.lists(st.integers(-3, 3), min_size=9, max_size=9))
def test_change_coordinates_preserves_the_embedding_identity(entries):
    T = sp.Matrix(3, 3, entries)
    emb = _embedded("quadratic lift")[0]
    if T.det() == 0:
        with pytest.raises(ValueError, match="invertible"):
            emb.change_coordinates(T)
        return
    new = emb.change_coordinates(T)
    r_f, r_h = new.identity_residuals()
    assert all(e == 0 for e in r_f) and all(e == 0 for e in r_h)
    Tn = np.array(T.tolist(), float)
    np.testing.assert_allclose(new.system.A, Tn @ emb.system.A @ np.linalg.inv(Tn), atol=1e-12)


small_ints = st.integers(-2, 2)


@settings(max_examples=20, deadline=None)
@given(F=st.lists(small_ints, min_size=9, max_size=9), G=st.lists(small_ints, min_size=9, max_size=9),
       g=st.lists(small_ints, min_size=3, max_size=3), c=st.lists(small_ints, min_size=3, max_size=3),
       point=st.lists(st.floats(-2, 2), min_size=3, max_size=3), u=inputs)
def test_random_bilinear_systems_embed_exactly(F, G, g, c, point, u):
    """ẋ = F x + g + u G x, h = c·x: the span closes in dimension ≤ 3 and (5) holds at a random x."""
    s = sp.symbols("s1:4", real=True)
    X = sp.Matrix(s)
    Fm, Gm = sp.Matrix(3, 3, F), sp.Matrix(3, 3, G)
    h = (sp.Matrix([c]) * X)[0]
    if h == 0:
        with pytest.raises(EmbeddingError, match="identically zero"):
            embed(Fm * X + sp.Matrix(g), Gm * X, h, s)
        return
    emb = embed(Fm * X + sp.Matrix(g), Gm * X, h, s)
    assert 1 <= emb.system.n <= 3
    # independent evaluation: z(x) is linear, z = W x, so d/dt z = W (F x + g + u G x)
    W = np.array(sp.Matrix(emb.coordinates).jacobian(X).tolist(), float)
    xv = np.array(point)
    z = W @ xv
    xdot = np.array(Fm.tolist(), float) @ xv + np.array(g, float) + u * (np.array(Gm.tolist(), float) @ xv)
    sysm = emb.system
    np.testing.assert_allclose(W @ xdot, sysm.A @ z + u * (sysm.B @ z) + sysm.b, atol=1e-9)
    np.testing.assert_allclose(sysm.C @ z, [np.dot(c, xv)], atol=1e-12)
