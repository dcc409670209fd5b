#!/usr/bin/env python3
"""Benchmark of the tunnel import: time and peak memory of each step, hull count and quality
figures for the synthetic scenes, the real drift and the real mine map, then a cached
re-import.

    .venv/bin/python tools/bench_import.py                 # all scenes (real ones if present)
    .venv/bin/python tools/bench_import.py intersection real mine

Each scene is imported from scratch in a process of its own (fresh output folder, empty
decomposition cache; peak memory is that process's resident size, children included), then
imported again with the same bytes and parameters (served from the cache). Targets on 2
cores: under 30 s end to end for the real drift, under 120 s and 4 GB peak for the mine map
(about 270 m of drift up a 45 m ramp), under 2 s for a cached re-import.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lhd_mujoco import paths
from lhd_mujoco.machine.envelope import import_params
from lhd_mujoco.tunnel import decompose, synth
from lhd_mujoco.tunnel.pipeline import import_tunnel

SCENES = ("straight", "intersection", "network", "real", "mine")
#: The real mine map (third-party data, read in place; see its README).
MINE_MAP = paths.SHARED_DATA_DIR / "jinchuan_mine_map" / "21_all_25_all.pcd"


def scan_for(name: str) -> Path | None:
    if name == "real":
        return paths.JINCHUAN_SCAN if paths.JINCHUAN_SCAN.is_file() else None
    if name == "mine":
        return MINE_MAP if MINE_MAP.is_file() else None
    scan = paths.SCANS_DIR / f"{name}.ply"
    if not synth.is_current(scan, name):
        t0 = time.perf_counter()
        synth.synthesize(name, scan)
        print(f"  synthesised {scan} in {time.perf_counter() - t0:.1f} s")
    return scan


def bench(name: str, work: Path) -> dict[str, object] | None:
    scan = scan_for(name)
    if scan is None:
        where = MINE_MAP if name == "mine" else paths.JINCHUAN_SCAN
        print(f"{name}: skipped (no scan at {where})")
        return None
    decompose.CACHE_DIR = work / f"cache-{name}"
    out = work / name
    t0 = time.perf_counter()
    result = import_tunnel(scan, out, import_params(), progress=False, force=True)
    total = time.perf_counter() - t0
    t0 = time.perf_counter()
    again = import_tunnel(scan, out, import_params(), progress=False)
    cached = time.perf_counter() - t0
    assert again.cached
    m = result.manifest
    q = m["quality"]
    mib = scan.stat().st_size / 2**20
    print(f"\n{name}: {scan.name}, {m['source']['points']} points, {mib:.1f} MiB")
    print(f"  {'step':<10} {'seconds':>8} {'peak MB':>8}")
    for row in m["steps"]:
        print(f"  {row['step']:<10} {row['seconds']:8.2f} {row['peak_rss_mb']:8.0f}")
    print(f"  {'total':<10} {total:8.2f}   (cached re-import {cached:.3f} s)")
    print(
        f"  hulls {m['counts']['hulls']} ({m['counts']['hull_vertices']} vertices), "
        f"visual triangles {m['counts']['visual_triangles']}, "
        f"route graph {m['route_graph']['junctions']} junction(s) "
        f"{m['route_graph']['ends']} end(s) {m['route_graph']['length_m']} m"
    )
    f, lk, c = q["fidelity"], q["leaks"], q["clearance"]
    print(
        f"  fidelity median {f['median']} m p95 {f['p95']} m ({f['rays']} rays); "
        f"leaks {lk['leaking']}/{lk['rays']}, ends closed {lk['ends_closed']}/{lk['ends']}; "
        f"clearance {c['placements']} placements, {c['touching']} touching, "
        f"min {c['min_clearance']} m; scan to surface median {q['surface_to_scan']['median']} m "
        f"p95 {q['surface_to_scan']['p95']} m"
    )
    return {
        "name": name,
        "total": total,
        "cached": cached,
        "hulls": m["counts"]["hulls"],
        "passed": result.quality_passed,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--one", metavar="DIR", help=argparse.SUPPRESS)
    parser.add_argument("scenes", nargs="*", metavar="SCENE", help=f"any of {', '.join(SCENES)}")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.scenes) - set(SCENES))
    if unknown:
        parser.error(f"unknown scene(s) {', '.join(unknown)} (choose from {', '.join(SCENES)})")
    if args.one:  # a child: one scene, so peak memory is this scene's alone
        row = bench(args.scenes[0], Path(args.one))
        if row:
            print("ROW " + json.dumps(row))
        return 0
    print(f"lhd_mujoco tunnel import benchmark, {os.cpu_count()} CPU cores")
    rows = []
    with tempfile.TemporaryDirectory(prefix="lhd-bench-") as tmp:
        for name in args.scenes or SCENES:
            child = subprocess.run(
                [sys.executable, __file__, name, "--one", tmp],
                capture_output=True,
                text=True,
                check=False,
            )
            for line in child.stdout.splitlines():
                if line.startswith("ROW "):
                    rows.append(json.loads(line[4:]))
                else:
                    print(line)
            if child.returncode:
                print(child.stderr, file=sys.stderr)
                return child.returncode
    print("\nsummary")
    for r in rows:
        print(
            f"  {r['name']:<13} {r['total']:6.1f} s, cached {r['cached']:.3f} s, "
            f"{r['hulls']} hulls, quality {'PASS' if r['passed'] else 'FAIL'}"
        )
    return 0 if all(r["passed"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
