"""ma2k sweep on a small grid: every study writes its CSV and its figure."""

from __future__ import annotations

import csv

from ma2k_bus.studies.sweep import QUICK, sweep


def test_quick_sweep_writes_every_study(tmp_path) -> None:
    files = sweep(tmp_path, grid=QUICK, progress=None)
    assert set(files) == {f"{s}.{ext}" for s in ("sequential_k1_k2", "parallel_k1_k5", "parallel_k3_k4",
                                                 "trees") for ext in ("csv", "png")} | {"heuristics.csv", "limits.csv"}
    trees = list(csv.DictReader((tmp_path / "trees.csv").open()))
    assert {r["expansions"] for r in trees} == {"10", "60", "90", "1000"}
    table = list(csv.DictReader((tmp_path / "heuristics.csv").open()))
    assert len(table) == 3 * 4 and all(r["thesis_nodes"] for r in table)
    limits = list(csv.DictReader((tmp_path / "limits.csv").open()))
    sequential = {r["workspace"]: r["nodes"] for r in table if r["run"] == "sequential C"}
    assert [r["workspace"] for r in limits] == list(sequential)
    for r in limits:
        assert r["forward_nodes"] == sequential[r["workspace"]]  # the same search as the plan's
        assert int(r["backward_nodes"]) > 0 and float(r["best_speedup"]) > 0
        assert float(r["best_k3"]) in QUICK.limits and float(r["best_k4"]) in QUICK.limits
    for name, path in files.items():
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader((tmp_path / "sequential_k1_k2.csv").open()))
    assert len(rows) == len(QUICK.k1) * len(QUICK.k2)
    # the seed's finding: a large K2 needs far fewer nodes than K2 = 1
    nodes = {(float(r["k1"]), float(r["k2"])): int(r["nodes"]) for r in rows}
    assert nodes[(1.0, 100.0)] < nodes[(1.0, 1.0)]
    k34 = list(csv.DictReader((tmp_path / "parallel_k3_k4.csv").open()))
    assert {"parallelisation_computational", "parallelisation_longitudinal", "path_length"} <= set(k34[0])
