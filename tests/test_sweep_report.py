"""The report's (α, ψ) picture from a sweep store (``designkit report --sweep STORE``).

* a store of the report's closed loop adds the heat maps to the semiglobal section as one more
  figure and ``data["sweep_picture"]``, whose fractions are the counts of the store's statuses;
  the section's status, claims and other data are untouched, and the stage keeps its entry point;
* a store of another loop, a store whose description was edited, a store without an α × ψ grid
  are one-line errors; ``designkit report`` exits 2 on them before running any stage;
* a grid with a law axis is cut at the report's law; the cache key changes with the done flags.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

xr = pytest.importorskip("xarray")
zarr = pytest.importorskip("zarr")
pytest.importorskip("distributed")

from designkit.analysis.sweep import sweep  # noqa: E402 - after the extra's importorskip
from designkit.analysis.sweep_study import STATUS_CODES  # noqa: E402
from designkit.feedback import recommended_law  # noqa: E402
from designkit.problems import drone  # noqa: E402
from designkit.report.context import ReportContext  # noqa: E402
from designkit.report.sections.sweep_picture import (  # noqa: E402
    FIGURE,
    check_store,
    store_fingerprint,
    with_sweep_picture,
)
from designkit.sections import SectionResult  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

STUDY = """
[study]
name = "picture"
t_final = 30.0
{law}

[axes]
alpha = [1.0, 3.0, 8.0]
psi = [0.5, 2.0, 6.0]
{extra_axis}

[[initial_states]]
name = "disk"
samples = 16
radius = 6.0
seed = 5

[record]
variables = ["status", "time_to_target", "max_W"]
W = {{ mu = 0.05, beta = 0.5, level = 60.0 }}

[run]
chunks = {{ alpha = 1 }}
"""


def _store(tmp: Path, name: str, law: str = "", extra_axis: str = "", stop_after: int | None = None) -> Path:
    p = tmp / f"{name}_sweep.toml"
    p.write_text(textwrap.dedent(STUDY.format(law=law, extra_axis=extra_axis)), encoding="utf-8")
    out = tmp / f"{name}.zarr"
    seen = []

    def stop(r):
        seen.append(r["block"])
        if stop_after is not None and len(seen) >= stop_after:
            raise KeyboardInterrupt

    sweep(p, out, workers=0, on_block=stop)
    return out


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("picture")
    return {"tmp": tmp, "good": _store(tmp, "good"),
            "baseline": _store(tmp, "baseline", law='law = "baseline"'),
            "laws": _store(tmp, "laws", extra_axis='law = ["baseline", "recommended"]'),
            "partial": _store(tmp, "partial", stop_after=1)}


def _ctx(store: Path | None) -> ReportContext:
    p = drone(1.0)
    return ReportContext.paper(p, recommended_law(p), 3.0, quick=True, sweep_store=store)


def _fake_section(ctx):
    return SectionResult(key="semiglobal", title="Theorem 2", data={"alpha_0": 1.25}, status="ok",
                         figures={"certified_vs_observed": None})


def _fractions(store: Path, sel: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Converged fraction and written count per (ψ, α), counted here from the raw statuses."""
    ds = xr.open_zarr(store)
    if sel:
        ds = ds.sel(sel)
    st = ds.status.transpose("psi", "alpha", "sample").values  # NaN where never written
    n = np.isfinite(st).sum(axis=-1)
    conv = (st == STATUS_CODES["converged"]).sum(axis=-1)
    with np.errstate(invalid="ignore"):
        return np.where(n > 0, conv / np.maximum(n, 1), np.nan), n


def test_the_picture_is_added_and_nothing_else_changes(stores):
    wrapped = with_sweep_picture(_fake_section, psi=2.0)
    assert (wrapped.__module__, wrapped.__qualname__) == (_fake_section.__module__,
                                                          _fake_section.__qualname__)
    plain = wrapped(_ctx(None))
    assert "sweep_picture" not in plain.data and FIGURE not in plain.figures
    res = wrapped(_ctx(stores["good"]))
    assert res.status == "ok" and res.data["alpha_0"] == 1.25 and "certified_vs_observed" in res.figures
    assert FIGURE in res.figures and hasattr(res.figures[FIGURE], "savefig")
    d = res.data["sweep_picture"]
    json.dumps(d, allow_nan=False)  # JSON-ready: no NaN, no numpy
    assert d["alpha"] == [1.0, 3.0, 8.0] and d["psi"] == [0.5, 2.0, 6.0]
    assert d["design_point"] == [3.0, 2.0] and (d["blocks_done"], d["blocks_total"]) == (3, 3)
    cf, n = _fractions(stores["good"])
    np.testing.assert_array_equal(np.array(d["trajectories"]), n)
    assert np.all(n == 16)
    np.testing.assert_allclose(np.array(d["converged_fraction"], dtype=float), cf, rtol=0, atol=1e-15)
    # the bounded fraction can only be smaller than the fraction that did not diverge, and the
    # converged ones are bounded only if they stayed below the level: bounded ≤ 1, converged ≤ 1
    bf = np.array(d["bounded_fraction"], dtype=float)
    assert np.all((bf >= 0) & (bf <= 1))
    assert 0.0 < np.nanmin(cf) and np.nanmax(cf) == 1.0  # the grid sees both regimes


def test_a_partial_store_draws_only_what_is_written(stores):
    res = with_sweep_picture(_fake_section)(_ctx(stores["partial"]))
    d = res.data["sweep_picture"]
    assert (d["blocks_done"], d["blocks_total"]) == (1, 3)
    cf = d["converged_fraction"]
    assert all(row[0] is not None for row in cf)  # α = 1, the block written
    assert all(row[1] is None and row[2] is None for row in cf)  # never written: blank, not 0
    assert store_fingerprint(stores["partial"]) != store_fingerprint(stores["good"])


def test_a_law_axis_is_cut_at_the_reports_law(stores):
    p = drone(1.0)
    info = check_store(stores["laws"], p, recommended_law(p), _ctx(None).observer)
    assert info["select"] == {"law": "recommended"} and info["pooled"] == []
    d = with_sweep_picture(_fake_section)(_ctx(stores["laws"])).data["sweep_picture"]
    cf, _ = _fractions(stores["laws"], {"law": "recommended"})
    np.testing.assert_allclose(np.array(d["converged_fraction"], dtype=float), cf, rtol=0, atol=1e-15)
    good = with_sweep_picture(_fake_section)(_ctx(stores["good"])).data["sweep_picture"]
    assert d["converged_fraction"] == good["converged_fraction"]  # same loop, same seeds


def test_stores_of_other_loops_or_edited_are_refused(stores, tmp_path):
    p = drone(1.0)
    obs = _ctx(None).observer
    with pytest.raises(ValueError, match="is not among them"):
        check_store(stores["baseline"], p, recommended_law(p), obs)
    with pytest.raises(ValueError, match="store not found"):
        check_store(tmp_path / "nothing.zarr", p, recommended_law(p), obs)
    # an edited description (here: another seed) no longer hashes to the store's digest
    import shutil

    edited = tmp_path / "edited.zarr"
    shutil.copytree(stores["good"], edited)
    g = zarr.open_group(str(edited), mode="r+")
    study = json.loads(g.attrs["study"])
    study["sets"][0]["seed"] = 6
    g.attrs["study"] = json.dumps(study)
    zarr.consolidate_metadata(str(edited))
    with pytest.raises(ValueError, match="does not hash to its digest"):
        check_store(edited, p, recommended_law(p), obs)
    # the wrapper never fails the section: a store gone bad is recorded, the status is kept
    res = with_sweep_picture(_fake_section)(_ctx(edited))
    assert res.status == "ok" and res.data["sweep_picture"]["status"] == "failed"
    assert FIGURE not in res.figures
    no_psi = tmp_path / "no_psi_sweep.toml"
    no_psi.write_text(textwrap.dedent(STUDY.format(law="", extra_axis="")).replace(
        "psi = [0.5, 2.0, 6.0]", ""), encoding="utf-8")
    sweep(no_psi, tmp_path / "no_psi.zarr", workers=0)
    with pytest.raises(ValueError, match="needs an alpha × psi grid"):
        check_store(tmp_path / "no_psi.zarr", p, recommended_law(p), obs)


def test_report_cli_refuses_a_store_of_another_loop_before_running(stores, tmp_path):
    cmd = [sys.executable, "-m", "designkit.cli.main", "report", "--quick", "--out", str(tmp_path / "r"),
           "--sweep", str(stores["baseline"])]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                          env={**__import__("os").environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2, proc.stderr[-2000:]
    err = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    assert err[-1].startswith("error: sweep store") and "is not among them" in err[-1]
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "r" / "certificate.json").exists()
