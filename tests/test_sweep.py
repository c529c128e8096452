"""Sweeps in one process: the study grammar, values against direct simulator calls, resume, plots,
and that everything else works without the [distributed] extra."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from designkit.analysis.sweep_study import STATUS_CODES, load_study, study_from_dict

xr = pytest.importorskip("xarray")
pytest.importorskip("zarr")
pytest.importorskip("distributed")

from designkit.analysis.sweep import sweep  # noqa: E402 - after the extra's importorskip
from designkit.analysis.sweep_plot import heatmap_data, plot_heatmaps  # noqa: E402

STUDY = """
[study]
name = "unit"
t_final = 30.0

[axes]
alpha = [1.0, 3.0, 8.0]
psi = [0.5, 2.0]

[[initial_states]]
name = "disk"
samples = 24
radius = 4.0
seed = 11

[record]
variables = ["status", "time_to_target", "max_eps", "max_W", "t_end", "final_z", "final_zhat",
             "initial_z", "initial_zhat", "n_accepted"]
W = { mu = 0.05, beta = 0.5, level = 60.0 }

[run]
chunks = { alpha = 2, psi = 2 }
"""


def _write(tmp_path: Path, text: str, name: str = "unit_sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def _values(store: Path) -> dict[str, np.ndarray]:
    ds = xr.open_zarr(store)
    return {v: np.asarray(ds[v].values) for v in ds.data_vars if v != "block_seconds"}


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    study = _write(tmp, STUDY)
    res = sweep(study, tmp / "full.zarr", workers=0)
    return study, tmp / "full.zarr", res


def test_values_equal_direct_simulator_calls(full_run):
    """Every stored value equals simulate_batch called on that grid point alone (the block groups
    two ψ values into one call: the grouping must not change a single number), and the initial
    states satisfy their definition: z(0) on 𝒵, ‖ẑ(0) − z(0)‖ ≤ ψ, |(z₂, z₃)(0) − target| ≤ R."""
    from designkit import feedback
    from designkit.problems import drone
    from designkit.simulation import simulate_batch

    study, store, res = full_run
    assert res.status == "complete" and res.blocks_done == res.blocks_total == 2
    ds = xr.open_zarr(store)
    prob = drone(1.0)
    law = feedback.recommended_law(prob)
    tgt = np.array(prob.feedback_target)
    for a in ds.alpha.values:
        for psi in ds.psi.values:
            pt = ds.sel(alpha=a, psi=psi)
            z0 = pt.initial_z.values
            zh0 = pt.initial_zhat.values
            assert np.max(np.abs(z0[:, 0] - z0[:, 1] ** 2 - z0[:, 2] ** 2)) < 1e-12
            assert np.all(np.linalg.norm(zh0 - z0, axis=1) <= psi * (1 + 1e-12))
            assert np.all(np.linalg.norm(z0[:, 1:] - tgt, axis=1) <= 4.0 * (1 + 1e-12))
            t1, t2 = (float(v) for v in tgt)
            from designkit.analysis.validate import _W_MONITOR

            ref = simulate_batch(prob, law, float(a), z0, zh0, 30.0,
                                 monitor=(_W_MONITOR, [t1, t2, 0.05, 0.5]))
            codes = np.array([STATUS_CODES[s] for s in ref.status])
            np.testing.assert_array_equal(pt.status.values, codes)
            np.testing.assert_array_equal(pt.final_z.values, ref.final_z)
            np.testing.assert_array_equal(pt.final_zhat.values, ref.final_zhat)
            np.testing.assert_array_equal(pt.time_to_target.values, ref.time_to_target)
            np.testing.assert_array_equal(pt.max_eps.values, ref.max_eps)
            np.testing.assert_array_equal(pt.max_W.values, ref.max_monitor)
            np.testing.assert_array_equal(pt.n_accepted.values, ref.n_accepted)
            # max W is a maximum over t ≥ 0, so it bounds W at t = 0 (computed here in numpy)
            xb, yb = zh0[:, 1] - t1, zh0[:, 2] - t2
            W0 = xb**2 + yb**2 + 0.05 * (np.hypot(xb, yb) * yb - 0.5 * xb * yb)
            assert np.all(pt.max_W.values >= W0 - 1e-12)
            # identity (10): ‖ε‖ never grows, so max ‖ε‖ = ‖ε(0)‖ up to the integration error
            np.testing.assert_allclose(pt.max_eps.values, np.linalg.norm(zh0 - z0, axis=1), rtol=1e-6)


def test_blocking_does_not_change_values(full_run, tmp_path):
    """The same study cut into 6 one-point blocks instead of 2 gives bit-identical values."""
    study, store, _ = full_run
    fine = _write(tmp_path, STUDY.replace("chunks = { alpha = 2, psi = 2 }",
                                          "chunks = { alpha = 1, psi = 1 }"))
    res = sweep(fine, tmp_path / "fine.zarr", workers=0)
    assert res.blocks_total == 6 and res.status == "complete"
    a, b = _values(store), _values(tmp_path / "fine.zarr")
    for v in a:
        if v != "done":
            np.testing.assert_array_equal(a[v], b[v], err_msg=v)


def test_interrupt_resume_and_noop(full_run, tmp_path):
    """An interrupt after one block leaves that block and its flag on disk and nothing else; the
    rerun computes exactly the missing block, the result equals the uninterrupted run, and a
    third run does nothing."""
    study, store, _ = full_run
    calls = []

    def stop_after_first(r):
        calls.append(r["block"])
        raise KeyboardInterrupt

    part = tmp_path / "part.zarr"
    r1 = sweep(study, part, workers=0, on_block=stop_after_first)
    assert r1.status == "interrupted" and r1.blocks_done == 1 and calls == [(0, 0)]
    ds = xr.open_zarr(part)
    assert (ds.done.values == 1).tolist() == [[True], [False]]  # unwritten flag: the fill value
    assert np.all(np.isnan(ds.status.sel(alpha=8.0).values))  # never written: fill value, not data
    assert np.all(np.isnan(ds.final_z.sel(alpha=8.0).values))
    r2 = sweep(study, part, workers=0)
    assert (r2.status, r2.blocks_run, r2.blocks_skipped) == ("complete", 1, 1)
    a, b = _values(store), _values(part)
    for v in a:
        np.testing.assert_array_equal(a[v], b[v], err_msg=v)
    r3 = sweep(study, part, workers=0)
    assert (r3.status, r3.blocks_run, r3.trajectories_run) == ("complete", 0, 0)


def test_store_of_another_study_is_refused(full_run, tmp_path):
    _, store, _ = full_run
    other = _write(tmp_path, STUDY.replace("t_final = 30.0", "t_final = 20.0"))
    with pytest.raises(ValueError, match="holds another study"):
        sweep(other, store, workers=0)


def test_heatmaps_count_the_statuses(full_run, tmp_path):
    """Converged and bounded fractions are the status counts per (α, ψ) divided by the samples;
    the median time is the median over converged trajectories."""
    _, store, _ = full_run
    d = heatmap_data(store, "alpha", "psi")
    ds = xr.open_zarr(store)
    for i, psi in enumerate(ds.psi.values):
        for j, a in enumerate(ds.alpha.values):
            st = ds.status.sel(alpha=a, psi=psi).values
            mw = ds.max_W.sel(alpha=a, psi=psi).values
            conv = st == STATUS_CODES["converged"]
            assert d["converged_fraction"][i, j] == conv.sum() / 24
            bnd = (conv | (st == STATUS_CODES["horizon"])) & (mw <= 60.0)
            assert d["bounded_fraction"][i, j] == bnd.sum() / 24
            t = ds.time_to_target.sel(alpha=a, psi=psi).values[conv]
            if t.size:
                assert d["median_time"][i, j] == np.median(t)
            else:
                assert np.isnan(d["median_time"][i, j])
    out = plot_heatmaps(store, tmp_path / "maps.png")
    assert Path(out["figure"]).stat().st_size > 10_000
    with pytest.raises(ValueError, match="not an axis"):
        heatmap_data(store, "alpha", "beta")
    with pytest.raises(ValueError, match=r"\.png, \.svg or \.pdf"):
        plot_heatmaps(store, tmp_path / "maps.txt")


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ({"axes": {"alpha": [1.0, -2.0]}}, "alpha must be a positive finite number"),
        ({"axes": {"alpha": [1.0], "beta": [1.0]}}, "unknown axis 'beta'"),
        ({"study": {"t_final": "long"}}, "study.t_final must be a number"),
        ({"study": {"exec": "import os"}}, r"\[study\] has unknown keys \['exec'\]"),
        ({"record": {"variables": ["status", "max_W"]}}, "max_W but no"),
        ({"initial_states": []}, "at least one"),
        ({"initial_states": [{"samples": 0}]}, "samples must be an integer"),
        ({"run": {"chunks": {"psi": 2}}}, "not an axis"),
        ({"study": {"observer": "kalman"}}, "study.observer must be 'paper'"),
    ],
)
def test_bad_studies_are_one_line_errors(edit, message):
    base = {"axes": {"alpha": [1.0]}, "initial_states": [{"samples": 4}]}
    base.update(edit)
    with pytest.raises(ValueError, match=message):
        study_from_dict(base)


def test_cli_exit_codes_and_json(full_run, tmp_path):
    from typer.testing import CliRunner

    from designkit.cli.main import app

    study, store, _ = full_run
    r = CliRunner().invoke(app, ["sweep", str(study), "--out", str(store), "--workers", "0", "--json"])
    assert r.exit_code == 0, r.output
    import json

    data = json.loads(r.stdout)
    assert (data["blocks_done"], data["blocks_total"], data["blocks_run"]) == (2, 2, 0)
    assert {"status", "max_W", "final_z", "done"} <= set(data["variables"])
    bad = _write(tmp_path, "[axes]\nalpha = [0]\n", "bad_sweep.toml")
    r = CliRunner().invoke(app, ["sweep", str(bad), "--out", str(tmp_path / "x.zarr")])
    assert r.exit_code == 2 and "alpha" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(app, ["sweep", "plot", str(store), "--x", "alpha", "--y", "alpha"])
    assert r.exit_code == 2 and "two different axes" in r.output


def test_without_the_extra_a_sweep_is_one_line_error(full_run, monkeypatch):
    from typer.testing import CliRunner

    from designkit.cli.main import app

    study, _, _ = full_run
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed → ImportError
    with pytest.raises(ValueError, match=r"designkit\[distributed\]"):
        sweep(study, Path(study).with_suffix(".zarr"), workers=0)
    r = CliRunner().invoke(app, ["sweep", str(study), "--out", "never.zarr"])
    assert r.exit_code == 2 and "designkit[distributed]" in r.output


def test_import_designkit_does_not_import_dask():
    code = ("import sys, designkit, designkit.cli.main, designkit.analysis.sweep_study; "
            "print(sorted(m for m in ('dask', 'distributed', 'xarray', 'zarr') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_example_study_parses():
    st = load_study(Path(__file__).parents[1] / "examples" / "alpha_psi_sweep.toml")
    assert st.dims == ("alpha", "psi") and st.shape == (9, 5) and st.samples == 256
    assert st.n_trajectories == 11520 and st.W == {"mu": 0.05, "beta": 0.5, "level": 100.0}


NOISY = """
[study]
name = "laws"
t_final = 20.0
noise_sigma = 0.02
noise_seed = 5

[axes]
law = ["paper", "baseline"]
u_max = [1.0, 2.0]
alpha = [2.0, 6.0]

[[initial_states]]
name = "given"
kind = "points"
z0 = [[34.0, 3.0, 5.0], [4.0, 0.0, -2.0], [1.25, 1.0, 0.5]]
zhat0 = [[-7.0, 5.0, 4.0], [4.5, 0.2, -1.5], [1.0, 1.0, 1.0]]

[record]
variables = ["status", "final_z", "final_zhat", "max_eps"]

[run]
chunks = { law = 2, u_max = 1, alpha = 2 }
"""


def test_law_and_u_max_axes_with_noise_match_direct_calls(tmp_path):
    """Each (law, u_max, α) point equals simulate_batch on that loop alone, with the noise seed
    SeedSequence([noise_seed, flat index of the point]) and the given initial rows."""
    from designkit.feedback import maillot_law, smooth_step_law
    from designkit.problems import drone
    from designkit.simulation import simulate_batch

    study = _write(tmp_path, NOISY)
    res = sweep(study, tmp_path / "laws.zarr", workers=0)
    assert res.status == "complete" and res.blocks_total == 2
    ds = xr.open_zarr(tmp_path / "laws.zarr")
    z0 = np.array([[34.0, 3.0, 5.0], [4.0, 0.0, -2.0], [1.25, 1.0, 0.5]])
    zh0 = np.array([[-7.0, 5.0, 4.0], [4.5, 0.2, -1.5], [1.0, 1.0, 1.0]])
    make = {"paper": maillot_law, "baseline": smooth_step_law}
    differs = 0
    for i, lname in enumerate(["paper", "baseline"]):
        for j, u in enumerate([1.0, 2.0]):
            prob = drone(u)
            law = make[lname](prob)
            for k, a in enumerate([2.0, 6.0]):
                flat = (i * 2 + j) * 2 + k
                state = np.random.SeedSequence([5, flat]).generate_state(1, np.uint64)[0]
                seed = int(state & 0x7FFFFFFFFFFFFFFF)
                ref = simulate_batch(prob, law, a, z0, zh0, 20.0, noise_sigma=0.02, seed=seed)
                pt = ds.sel(law=lname, u_max=u, alpha=a)
                np.testing.assert_array_equal(pt.final_z.values, ref.final_z)
                np.testing.assert_array_equal(pt.max_eps.values, ref.max_eps)
                clean = simulate_batch(prob, law, a, z0, zh0, 20.0)
                differs += int(not np.array_equal(clean.final_z, ref.final_z))
    assert differs == 8  # the noise reaches every loop (else the seed test above would be empty)


def test_cell_engine_executor_arguments_are_checked():
    from designkit.certificates.cells import certify_lyapunov_cells
    from designkit.feedback import recommended_law
    from designkit.problems import drone

    p = drone(1.0)
    law = recommended_law(p)
    with pytest.raises(ValueError, match="executor must have a map"):
        certify_lyapunov_cells(p, law, levels=(25.0, 50.0), executor=object())
    with pytest.raises(ValueError, match="batch_cells must be a positive integer"):
        certify_lyapunov_cells(p, law, levels=(25.0, 50.0), batch_cells=0)


def test_overwrite_deletes_only_sweep_stores(full_run, tmp_path):
    study, _, _ = full_run
    precious = tmp_path / "not_a_store"
    precious.mkdir()
    (precious / "thesis.tex").write_text("keep me", encoding="utf-8")
    with pytest.raises(ValueError, match="not a"):
        sweep(study, precious, workers=0, overwrite=True)
    assert (precious / "thesis.tex").read_text(encoding="utf-8") == "keep me"


def test_task_size_aims_at_the_target_time_and_shrinks_at_the_tail():
    """Tasks hold ⌊task_seconds / seconds_per_block⌋ blocks (1 before any measurement), never more
    than ⌈remaining / (4 threads)⌉, never fewer than one, never more than what is left."""
    from designkit.analysis.sweep import task_size

    assert task_size(1000, 2, None) == 1
    assert task_size(1000, 2, 0.05, 0.5) == 10  # 10 blocks × 0.05 s = the 0.5 s target
    assert task_size(1000, 2, 0.3, 0.5) == 1  # a block longer than half the target: one a task
    assert task_size(1000, 2, 2.0, 0.5) == 1
    for rem in range(1, 200):
        for thr in (1, 2, 7):
            for spb in (None, 1e-6, 0.01, 0.1, 5.0):
                k = task_size(rem, thr, spb, 0.5)
                assert 1 <= k <= rem
                assert k <= max(1, -(-rem // (4 * thr)))
                if spb and k > 1:
                    assert k * spb <= 0.5 + 1e-12


def test_run_task_writes_then_flags_skips_done_blocks_and_stops_on_the_stop_file(full_run, tmp_path):
    """The worker side of a sweep: a task writes its blocks (equal to the reference run), a rerun
    of the same task (its worker died after writing) skips them, and the stop file stops a task
    before its first block, writing nothing."""
    from designkit.analysis.sweep import run_task
    from designkit.analysis.sweep_store import create_store
    from designkit.analysis.sweep_study import load_study

    study_path, store, _ = full_run
    st = load_study(study_path)
    out = tmp_path / "tasks.zarr"
    create_store(st, out)
    stop = tmp_path / "stop"
    stop.touch()
    assert run_task(st, st.blocks(), str(out), str(stop)) == []
    assert not np.any(xr.open_zarr(out).done.values == 1)
    stop.unlink()
    first = run_task(st, st.blocks(), str(out), str(stop))
    assert [r["block"] for r in first] == st.blocks() and not any(r.get("skipped") for r in first)
    assert all("arrays" not in r for r in first)  # the worker wrote them: only numbers come back
    assert sum(r["trajectories"] for r in first) == st.n_trajectories
    again = run_task(st, st.blocks(), str(out), str(stop))
    assert all(r.get("skipped") for r in again)
    a, b = _values(store), _values(out)
    for v in a:
        np.testing.assert_array_equal(a[v], b[v], err_msg=v)


def test_a_process_that_cannot_open_the_store_says_so(full_run, tmp_path):
    from designkit.analysis.sweep_store import cached_writer
    from designkit.analysis.sweep_study import load_study

    st = load_study(full_run[0])
    with pytest.raises(ValueError, match="cannot open the sweep store .* for writing on host"):
        cached_writer(st, tmp_path / "nowhere.zarr")
    other = load_study(_write(tmp_path, STUDY.replace('name = "unit"', 'name = "other"'), "o_sweep.toml"))
    with pytest.raises(ValueError, match="holds another study"):
        cached_writer(other, full_run[1])


def test_cells_on_hands_every_cell_certificate_to_its_executor():
    """Inside cells_on(executor) a certify_lyapunov_cells call given no executor evaluates its
    levels on that executor, in batches, and the certificate is the single-process one."""
    from concurrent.futures import ThreadPoolExecutor

    from designkit.certificates.cells import cells_on, certify_lyapunov_cells
    from designkit.feedback import recommended_law
    from designkit.problems import drone

    class Counting:
        def __init__(self, pool):
            self.pool, self.batches = pool, 0

        def map(self, fn, items):
            items = list(items)
            self.batches += len(items)
            return list(self.pool.map(fn, items))

    p = drone(1.0)
    law = recommended_law(p)
    kw = {"levels": (25.0, 50.0), "n_initial": 24, "max_cells": 20_000, "max_depth": 4}
    a = certify_lyapunov_cells(p, law, **kw)
    with ThreadPoolExecutor(2) as pool:
        ex = Counting(pool)
        with cells_on(ex, 50):
            b = certify_lyapunov_cells(p, law, **kw)
        assert ex.batches >= 4
        n = ex.batches
        c = certify_lyapunov_cells(p, law, **kw)  # outside the block: nothing goes there
        assert ex.batches == n
    for f in ("leaves", "classes", "lfv_hi", "vx_abs", "grad_hi"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
        np.testing.assert_array_equal(getattr(a, f), getattr(c, f), err_msg=f)
    assert (a.status, a.m, a.G) == (b.status, b.m, b.G)
    with pytest.raises(ValueError, match="executor must have a map"):
        with cells_on(object()):
            pass


def test_direct_chunk_writes_equal_zarrs_own_writes(full_run, tmp_path):
    """The writer's direct chunk files (Zarr v2 by its specification, edge chunks padded) read back
    through zarr/xarray exactly as zarr's own region writes of the same blocks do (here a 3 × 2
    grid in 2 × 2 blocks: the second block is an edge block)."""
    from designkit.analysis.sweep_store import StoreWriter, create_store
    from designkit.analysis.sweep_study import load_study, run_block

    st = load_study(full_run[0])
    results = [run_block(st, b) for b in st.blocks()]
    stores = []
    for direct in (True, False):
        out = tmp_path / f"direct_{direct}.zarr"
        create_store(st, out)
        w = StoreWriter(st, out)
        assert w.files is not None
        if not direct:
            w.files = None  # zarr's own setitem
        for r in results:
            assert not w.is_done(r["block"])
            w.write(r)
            assert w.is_done(r["block"])
        stores.append(_values(out))
    assert set(stores[0]) == set(stores[1])
    for v in stores[0]:
        np.testing.assert_array_equal(stores[0][v], stores[1][v], err_msg=v)
    ref = _values(full_run[1])
    for v in ref:
        np.testing.assert_array_equal(stores[0][v], ref[v], err_msg=v)
