"""``designkit derive``: the moving-frame form (4) and the state-affine embedding (5)."""

from __future__ import annotations

from typing import Any

import typer
from rich.table import Table

from designkit.cli.common import PROBLEM_HELP, console, print_json, resolve_inputs, user_errors


def _matrix_text(rows: list[list[float]]) -> str:
    cells = [[f"{v:g}" for v in row] for row in rows]
    width = max((len(c) for row in cells for c in row), default=1)
    return "\n".join("[" + " ".join(c.rjust(width) for c in row) + "]" for row in cells)


def _show(data: dict[str, Any]) -> None:
    mf = data["moving_frame"]
    if mf is not None:
        t = Table(title="Moving frame (3) → (4)")
        t.add_column("model")
        t.add_column("equations")
        t.add_column("output")
        t.add_row("original (1)", "\n".join(mf["original"]["equations"]), mf["original"]["output"])
        t.add_row("frame (3)", "\n".join(mf["frame"]), "")
        t.add_row("moving frame (4)", "\n".join(mf["reduced"]["equations"]), mf["reduced"]["output"])
        console.print(t)
    elif data["model"] is not None:
        t = Table(title="Embedded model")
        t.add_column("equations")
        t.add_column("output")
        t.add_row("\n".join(data["model"]["equations"]), data["model"]["output"])
        console.print(t)
    t = Table(title=f"Embedding (5) of {data['problem']}")
    t.add_column("coordinate")
    t.add_column("z(x)")
    for c in data["coordinates"]:
        t.add_row(c["symbol"], c["expression"])
    console.print(t)
    has_bu = "b_u" in data
    m = Table(title="ż = A z + u (B z + b_u) + b,  s = C z" if has_bu else "ż = A z + u B z + b,  s = C z")
    keys = ("A", "B", "b_u", "b", "C") if has_bu else ("A", "B", "b", "C")
    for k in keys:
        m.add_column(k)
    cells = [_matrix_text(data["A"]), _matrix_text(data["B"])]
    if has_bu:
        cells.append(_matrix_text([[v] for v in data["b_u"]]))
    cells += [_matrix_text([[v] for v in data["b"]]), _matrix_text(data["C"])]
    m.add_row(*cells)
    console.print(m)
    if data["relations"]:
        console.print("[bold]invariant relations[/] (vanish on the image of z): "
                      + ", ".join(f"{r} = 0" for r in data["relations"]))
    else:
        console.print("[bold]invariant relations[/]: (none)")
    console.print(f"u ∈ [{data['u_min']:g}, {data['u_max']:g}]")


def derive(
    problem: str = typer.Option("drone", "--problem", "-p", help=PROBLEM_HELP),
    u_max: float = typer.Option(None, "--u-max",
                                help="Input bound u_max of the built-in drone (default 1)."),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Derive the moving-frame form (4) and the state-affine embedding (5) of a problem.

    JSON keys: problem (its name), moving_frame (null for a problem file without an original planar
    model), coordinates, A, B, b, C (nested lists of numbers), relations, model, u_min, u_max,
    b_u (only when the input vector of ż = A z + u (B z + b_u) + b is not zero).
    """
    # lazy: the report layer imports casadi, cvxpy and matplotlib, kept off `designkit --help`
    from designkit.report.sections.embedding import derivation_data

    with user_errors():
        prob, _, _ = resolve_inputs(problem, u_max=u_max, with_law=False)
        data = derivation_data(prob)
        if prob.system.has_input_vector:  # the key only then: the drone's JSON is unchanged
            data["b_u"] = prob.system.b_u.tolist()
    if json_out:
        print_json(data)
    else:
        _show(data)


def register(app: typer.Typer) -> None:
    """Add this command to the ``designkit`` application.

    Parameters
    ----------
    app : typer.Typer
        The ``designkit`` application.
    """
    app.command("derive")(derive)
