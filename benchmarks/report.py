"""Benchmark of the certificate report: full and ``--quick`` runs, each in a new process.

    python benchmarks/report.py [--only full|quick] [--warm]

Targets (issue 8): the full report under 120 s and ``--quick`` under 30 s on 2 cores, from a cold
start.  "Cold" means a new Python process *and* an empty numba compile cache (a fresh
``NUMBA_CACHE_DIR``), so compile time is included; ``--warm`` keeps the default numba cache (as a
user's second run would).  Prints the wall time of each run, its exit status, and the time of
every stage from ``DIR/timings.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGETS = {"full": 120.0, "quick": 30.0}


def run(kind: str, warm: bool) -> dict[str, object]:
    """Run ``designkit report`` (``--quick`` when kind == "quick") in a new process and time it."""
    out = Path(tempfile.mkdtemp(prefix=f"designkit-report-{kind}-"))
    env = dict(os.environ, MPLBACKEND="Agg", COLUMNS="120")
    if not warm:
        # the simulator keeps its generated kernels (and numba their machine code) in
        # $DESIGNKIT_CACHE_DIR; a fresh one makes the run pay every compile
        cold = tempfile.mkdtemp(prefix="designkit-cold-cache-")
        env["DESIGNKIT_CACHE_DIR"] = cold
        env["NUMBA_CACHE_DIR"] = str(Path(cold) / "numba")
    cmd = [sys.executable, "-m", "designkit.cli.main", "report", "--out", str(out)]
    if kind == "quick":
        cmd.append("--quick")
    t0 = time.perf_counter()
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    timings = {}
    tpath = out / "timings.json"
    if tpath.is_file():
        timings = json.loads(tpath.read_text())
    verified = None
    cpath = out / "certificate.json"
    if cpath.is_file():
        verified = json.loads(cpath.read_text()).get("verified")
    return {"kind": kind, "wall_s": wall, "cpu_s": cpu, "rc": proc.returncode, "timings": timings,
            "out": str(out), "verified": verified, "stderr": proc.stderr[-2000:]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("full", "quick"), default=None)
    ap.add_argument("--warm", action="store_true", help="keep the default compile caches")
    args = ap.parse_args()
    kinds = [args.only] if args.only else ["quick", "full"]
    start = "warm compile caches" if args.warm else "cold (new process, empty kernel and numba caches)"
    print(f"cores: {os.cpu_count()}  load average: {os.getloadavg()[0]:.1f}  start: {start}")
    results = [run(k, args.warm) for k in kinds]
    ok_all = True
    for r in results:
        target = TARGETS[str(r["kind"])]
        ok = r["rc"] in (0, 1) and float(r["wall_s"]) < target  # type: ignore[arg-type]
        ok_all &= ok
        print(f"\n{r['kind']:>5}: {r['wall_s']:.1f} s wall, {r['cpu_s']:.1f} s CPU (target < {target:.0f} s "
              f"wall: {'met' if ok else 'MISSED'})  exit {r['rc']}  verified={r['verified']}"
              f"  -> {r['out']}/report.html")
        for k, v in sorted(r["timings"].items(), key=lambda kv: -kv[1]):  # type: ignore[union-attr]
            print(f"        {k:<16} {v:8.2f} s")
        if r["rc"] not in (0, 1):
            print(r["stderr"])
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
