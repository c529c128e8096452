"""StateAffineSystem / Problem validation and the drone problem's basic facts."""

import math
from pathlib import Path

import numpy as np
import pytest

from designkit import StateAffineSystem
from designkit.problems import drone


def _sys(**kw):
    base = dict(A=np.zeros((3, 3)), B=np.zeros((3, 3)), b=np.zeros(3), C=[[1, 0, 0]],
                u_min=-1.0, u_max=1.0)
    base.update(kw)
    return StateAffineSystem(**base)


@pytest.mark.parametrize(
    "kw, fragment",
    [
        (dict(A=np.zeros((3, 2))), "A must be square"),
        (dict(B=np.zeros((2, 2))), "B must have the shape of A"),
        (dict(b=np.zeros(2)), "b must have shape (3,)"),
        (dict(C=np.zeros((1, 2))), "C must have 3 columns"),
        (dict(A=[[0, 0, 0], [0, math.nan, 0], [0, 0, 0]]), "A has non-finite"),
        (dict(u_min=1.0, u_max=1.0), "u_min must be < u_max"),
        (dict(u_max=math.inf), "u_max must be finite"),
    ],
)
def test_state_affine_system_rejects_bad_input(kw, fragment):
    with pytest.raises(ValueError, match=None) as info:
        _sys(**kw)
    assert fragment in str(info.value)


@pytest.mark.parametrize("u_max", [0.0, -1.0, math.nan, "abc"])
def test_drone_rejects_nonpositive_u_max(u_max):
    with pytest.raises(ValueError, match="u_max"):
        drone(u_max)


@pytest.mark.parametrize("u_max", [0.5, 1.0, 3.0])
def test_drone_target_is_equilibrium_on_manifold(u_max):
    p = drone(u_max)
    r = 1.0 / u_max
    z = p.z_target
    # z* = (x̃² + ỹ², x̃, ỹ) at (x̃, ỹ) = (0, −r): on the manifold and an equilibrium at u_max
    np.testing.assert_allclose(z, [r * r, 0.0, -r], atol=1e-15)
    assert abs(p.system.relation_residuals(z)[0]) < 1e-15
    np.testing.assert_allclose(p.system.vector_field(z, u_max), 0.0, atol=1e-15)
    # and not an equilibrium at any other input value
    assert np.max(np.abs(p.system.vector_field(z, 0.5 * u_max))) > 0.1 * r


# ---------------------------------------------------------------------------------------------
# TOML problem files
# ---------------------------------------------------------------------------------------------
import sympy as sp  # noqa: E402

from designkit.problems import load_problem  # noqa: E402
from designkit.problems.toml_problem import load_toml_problem  # noqa: E402

EXAMPLE_TOML = str(Path(__file__).resolve().parents[1] / "examples" / "custom_system.toml")

# the drone (5) at u_max = 1 written as a problem file; the matrices are the paper's (Section 2.1)
DRONE_TOML = """
name = "drone from a file"
[system]
A = [[0, 2, 0], [0, 0, 0], [0, 0, 0]]
B = [[0, 0, 0], [0, 0, 1], [0, -1, 0]]
b = [0, 1, 0]
C = [[1, 0, 0]]
u_min = -1.0
u_max = 1.0
relations = ["z1 - z2**2 - z3**2"]
[target]
z = [1.0, 0.0, -1.0]
u = 1.0
feedback_indices = [1, 2]
"""


def _write(tmp_path, text, name="p.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_toml_drone_equals_builtin(tmp_path):
    p = load_toml_problem(_write(tmp_path, DRONE_TOML))
    q = drone(1.0)
    for key in ("A", "B", "b", "C"):
        np.testing.assert_array_equal(getattr(p.system, key), getattr(q.system, key))
    np.testing.assert_array_equal(p.z_target, q.z_target)
    assert p.feedback_indices == (1, 2) and p.name == "drone from a file"
    z1, z2, z3 = p.system.symbols
    assert sp.expand(p.system.relations[0] - (z1 - z2**2 - z3**2)) == 0


def test_toml_model_only_derives_the_matrices(tmp_path):
    text = """
[system]
u_min = -1.0
u_max = 1.0
[target]
z = [1.0, 0.0, -1.0]
u = 1.0
feedback_indices = [1, 2]
[model]
states = ["xt", "yt"]
drift = ["1", "0"]
control_field = ["yt", "-xt"]
output = "xt**2 + yt**2"
"""
    p = load_toml_problem(_write(tmp_path, text))
    np.testing.assert_array_equal(p.system.A, [[0, 2, 0], [0, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(p.system.B, [[0, 0, 0], [0, 0, 1], [0, -1, 0]])
    assert len(p.system.relations) == 1 and p.reduced is not None


def test_example_custom_system_loads_and_target_is_equilibrium():
    p = load_problem(EXAMPLE_TOML)
    assert p.system.n == 5 and p.feedback_indices == (1, 3)
    np.testing.assert_allclose(p.feedback_target, [0.0, -1.0])
    np.testing.assert_allclose(p.system.vector_field(p.z_target, p.u_target), 0.0, atol=1e-15)
    # z* = z(x̃, ỹ) at (0, −1) with z = (x̃² + 2ỹ², x̃, x̃ỹ, ỹ, x̃² − ỹ²)
    np.testing.assert_allclose(p.z_target, [2.0, 0.0, 0.0, -1.0, -1.0])


@pytest.mark.parametrize(
    "old, new, fragment",
    [
        ("[system]", "[sys]", "unknown key(s) ['sys']"),
        ("u_max = 1.0\n", "", "[system]: missing key 'u_max'"),
        ("A = [[0, 2, 0], [0, 0, 0], [0, 0, 0]]", "A = [[0, 2], [0, 0], [0, 0]]", "A must be square"),
        ("b = [0, 1, 0]", "b = [0, 1]", "b must have shape (3,)"),
        ("C = [[1, 0, 0]]", "C = [[1, 0]]", "C must have 3 columns"),
        ("b = [0, 1, 0]", 'b = [0, "one", 0]', "b must be a numeric array"),
        ("u_min = -1.0", "u_min = 2.0", "u_min must be < u_max"),
        # an equilibrium of (5) off the manifold 𝒵
        ("z = [1.0, 0.0, -1.0]", "z = [2.0, 0.0, -1.0]", "not satisfy the relation"),
        # the paper's printed z* = (r², −r, 0): on 𝒵 but not an equilibrium
        ("z = [1.0, 0.0, -1.0]", "z = [1.0, -1.0, 0.0]", "not an equilibrium"),
        ("z = [1.0, 0.0, -1.0]", "z = [1.0, 0.0]", "z_target must have shape (3,)"),
        ("feedback_indices = [1, 2]", "feedback_indices = [1, 7]", "feedback_indices (1, 7) out of range"),
        ("feedback_indices = [1, 2]", "feedback_indices = 1", "must be a non-empty list of integers"),
        ('"z1 - z2**2 - z3**2"', '"z1 - z2**2 - w**2"', "unknown names ['w']"),
        ('"z1 - z2**2 - z3**2"', '"z1 - z2**2"', "is not invariant under (5)"),
        ('"z1 - z2**2 - z3**2"', '"z1 - (("', "not a valid sympy expression"),
        ("u = 1.0", "u = 3.0", "outside the input bounds"),
        ("u = 1.0", 'u = "max"', "'u' must be a finite number"),
    ],
)
def test_toml_errors_name_the_key(tmp_path, old, new, fragment):
    assert old in DRONE_TOML
    f = _write(tmp_path, DRONE_TOML.replace(old, new, 1))
    with pytest.raises(ValueError) as info:
        load_toml_problem(f)
    msg = str(info.value)
    assert fragment in msg, msg
    assert str(f) in msg


def test_toml_model_coordinates_are_checked(tmp_path):
    text = DRONE_TOML + """
[model]
states = ["xt", "yt"]
drift = ["1", "0"]
control_field = ["yt", "-xt"]
output = "xt**2 + yt**2"
coordinates = ["xt**2 + yt**2", "xt", "-yt"]
"""
    # the coordinates (x̃² + ỹ², x̃, −ỹ) satisfy a system with the opposite sign of B's rotation,
    # which the file's B contradicts
    with pytest.raises(ValueError, match=r"\[system\]: B = .* disagrees with the embedding of \[model\]"):
        load_toml_problem(_write(tmp_path, text))
    ok = load_toml_problem(_write(tmp_path, text.replace('"-yt"]', '"yt"]')))
    assert ok.coordinates is not None and ok.reduced is not None


def test_toml_matrices_disagreeing_with_the_model(tmp_path):
    text = DRONE_TOML.replace("A = [[0, 2, 0]", "A = [[0, 3, 0]") + """
[model]
states = ["xt", "yt"]
drift = ["1", "0"]
control_field = ["yt", "-xt"]
output = "xt**2 + yt**2"
"""
    with pytest.raises(ValueError, match="A = .* disagrees with the embedding"):
        load_toml_problem(_write(tmp_path, text))


def test_toml_syntax_error_and_missing_file(tmp_path):
    with pytest.raises(ValueError, match="not valid TOML"):
        load_toml_problem(_write(tmp_path, "[system\nA = 1"))
    with pytest.raises(FileNotFoundError, match="problem file not found"):
        load_toml_problem(tmp_path / "absent.toml")
    with pytest.raises(ValueError, match="unknown problem"):
        load_problem(tmp_path / "problem.json")


def test_readme_problem_file_example_loads(tmp_path):
    """The TOML block of README's section "Problem files (TOML)" is a valid problem."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("## Problem files (TOML)", 1)[1]
    block = section.split("```toml", 1)[1].split("```", 1)[0]
    p = load_toml_problem(_write(tmp_path, block))
    assert p.name == "my system" and p.system.n == 3 and p.reduced is not None
    np.testing.assert_array_equal(p.system.A, drone(1.0).system.A)


def test_toml_model_that_does_not_embed(tmp_path):
    text = """
[system]
u_min = -1.0
u_max = 1.0
[target]
z = [0.0]
u = 0.0
feedback_indices = [0]
[model]
states = ["s"]
drift = ["s**2"]
control_field = ["0"]
output = "s"
"""
    with pytest.raises(ValueError, match=r"\[model\]: cannot embed the model: .*did not close"):
        load_toml_problem(_write(tmp_path, text))
    with pytest.raises(ValueError, match="'drift' must have 1 entries"):
        load_toml_problem(_write(tmp_path, text.replace('drift = ["s**2"]', 'drift = ["s", "0"]')))
    with pytest.raises(ValueError, match="unknown names"):
        load_toml_problem(_write(tmp_path, text.replace('output = "s"', 'output = "q"')))
