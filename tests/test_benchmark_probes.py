"""The GPU windows' probes (benchmarks/probe/drive_probe.py, benchmarks/probe/bits_ab.py,
benchmarks/diagram_gap.py) run end to end on the CPU at toy sizes, so that a broken script does not
cost a scarce GPU call; their own checks (the same bits across skins, across trees) can fail."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from scripts import load_script

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def test_drive_probe_runs_every_case_and_finds_the_same_bits_at_every_skin(tmp_path):
    probe = load_script(BENCH / "probe", "drive_probe")
    out = tmp_path / "drive.json"
    probe.main(["--device", "cpu", "--L", "8", "--warm", "20", "--steps", "20", "--repeats", "1",
                "--skins", "0.4,0.7", "--cases", "bench,v2+1v10,diagram", "--step-path", "auto", "--out", str(out)])
    rows = json.loads(out.read_text())["rows"]
    assert [(r["case"], r["skin"]) for r in rows] == [(c, s) for c in ("bench", "v2+1v10", "diagram") for s in (0.4, 0.7)]
    assert all(r["same_bits_as_first_skin"] for r in rows)
    assert all(r["us_per_step"] > 0 and r["particle_steps_per_s"] == pytest.approx(64 * 64 / r["us_per_step"] * 1e6)
               for r in rows)
    cases = probe.cases(80.0)
    assert {len(v) for v in cases.values()} == {64}
    assert sorted({(p.V0, p.friction_ratio) for p in cases["diagram"]}) == sorted(
        (v, q) for v in probe.DIAGRAM_V0 for q in probe.DIAGRAM_RATIO)


def test_bits_ab_passes_the_same_tree_and_fails_a_changed_state(tmp_path, capsys):
    bits = load_script(BENCH / "probe", "bits_ab")
    a = tmp_path / "a.npz"
    bits.main(["--device", "cpu", "--steps", "30", "--save", str(a)])
    with pytest.raises(SystemExit) as same:
        bits.main(["--device", "cpu", "--steps", "30", "--save", str(tmp_path / "b.npz"), "--compare", str(a)])
    assert same.value.code == 0 and "bits: all the same" in capsys.readouterr().out
    ref = dict(np.load(a))
    ref["blocks_float32_x"][3, 7, 0] = np.nextafter(ref["blocks_float32_x"][3, 7, 0], np.float32(np.inf))
    np.savez(a, **ref)
    with pytest.raises(SystemExit) as changed:
        bits.main(["--device", "cpu", "--steps", "30", "--save", str(tmp_path / "c.npz"), "--compare", str(a)])
    assert changed.value.code == 1 and "bits: 1 of 8 arrays differ" in capsys.readouterr().out


def test_diagram_gap_dry_run_reports_both_variants(tmp_path, capsys):
    gap = load_script(BENCH, "diagram_gap")
    gap.main(["--device", "cpu", "--L", "6", "--t-end", "0.02", "--out", str(tmp_path)])
    rows = json.loads((tmp_path / "diagram_gap.json").read_text())
    assert [r["variant"] for r in rows] == ["production", "no recorders"]
    assert all(r["points"] == 64 and r["steps"] == 20 and r["batch_wall_seconds"] > 0 for r in rows)
    assert "no recorders" in capsys.readouterr().out


def test_the_gpu_shell_scripts_parse(tmp_path):
    """Every shell script under benchmarks/ and media/ parses (bash -n): a syntax error found on a GPU
    machine costs a call; and the check itself rejects a broken script."""
    import subprocess

    scripts = sorted(BENCH.glob("*.sh")) + sorted((BENCH.parent / "media").rglob("*.sh"))
    assert len(scripts) > 5
    for s in scripts:
        r = subprocess.run(["bash", "-n", str(s)], capture_output=True, text=True)
        assert r.returncode == 0, f"{s}: {r.stderr}"
    broken = tmp_path / "broken.sh"
    broken.write_text("if true; then\n  echo unfinished\n")
    assert subprocess.run(["bash", "-n", str(broken)], capture_output=True).returncode != 0


@pytest.mark.parametrize("script", ["bench_engine.py", "diagram_gap.py"])
def test_ab_scripts_import_the_tree_that_pythonpath_names(tmp_path, script):
    """The A/B campaigns time an older tree by putting it on PYTHONPATH; the benchmark scripts must then
    import that tree's warplane, not this checkout's (they did, so an A/B timed one tree twice).  A
    stand-in tree whose warplane announces itself is imported; without it, this checkout's is."""
    import os
    import subprocess
    import sys

    fake = tmp_path / "tree" / "warplane"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise SystemExit('stand-in tree imported')\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "tree"))
    r = subprocess.run([sys.executable, str(BENCH / script), "--help"], capture_output=True, text=True, env=env)
    assert "stand-in tree imported" in r.stderr, r.stderr[-2000:]
    env["PYTHONPATH"] = str(tmp_path)  # names no tree with a warplane: this checkout's
    r = subprocess.run([sys.executable, str(BENCH / script), "--help"], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and "stand-in" not in r.stderr, r.stderr[-2000:]


def test_compare_points_finds_equal_runs_equal_and_flags_a_changed_phase_or_number(tmp_path):
    """compare_points.py (the check that a faster tree reproduces a stored sweep): equal point files
    pass, with wall times and round-off zeros left out; a changed phase, a number beyond the tolerance
    or a missing stored point fail."""
    cp = load_script(BENCH, "compare_points")
    new, old = tmp_path / "new", tmp_path / "old"
    new.mkdir()
    old.mkdir()
    rec = {"key": "a", "phase": "lanes", "order_parameter": 0.5, "series": [1.0, 2.0, 3.0],
           "order_parameter_std": 1e-17, "batch_wall_seconds": 10.0, "nested": {"x": 1e-3}}
    other = dict(rec, series=[1.0, 2.0, 3.0 * (1 + 1e-12)], order_parameter_std=3e-17, batch_wall_seconds=99.0)
    (new / "a.json").write_text(json.dumps(rec))
    (old / "a.json").write_text(json.dumps(other))
    out = tmp_path / "cmp.json"
    assert cp.main([str(new), str(old), "--out", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["points"] == 1 and d["same_phase"] == 1 and d["numbers_compared"] == 6
    assert d["exactly_equal"] == 4 and 0 < d["max_rel_diff"] < 1e-11
    (old / "a.json").write_text(json.dumps(dict(other, phase="gas")))
    assert cp.main([str(new), str(old)]) == 1
    (old / "a.json").write_text(json.dumps(dict(other, order_parameter=0.51)))
    assert cp.main([str(new), str(old)]) == 1
    (old / "a.json").unlink()
    assert cp.main([str(new), str(old)]) == 1


def test_sass_count_counts_instructions_and_loop_bodies():
    """sass_count.py's parser on a hand-written nvdisasm listing: instructions (predicated ones too),
    one loop per backward branch with its body's size and MUFU.RCP count; forward branches are no loops."""
    sc = load_script(BENCH / "probe", "sass_count")
    listing = """
        /*0000*/                   MOV R1, c[0x0][0x28] ;
.L_x_1:
        /*0010*/                   MUFU.RCP R2, R3 ;
        /*0020*/              @!P0 FADD R4, R4, R2 ;
.L_x_2:
        /*0030*/                   IADD3 R5, R5, 0x1, RZ ;
        /*0040*/               @P1 BRA `(.L_x_2) ;
        /*0050*/              @!P2 BRA `(.L_x_1) ;
        /*0060*/                   BRA `(.L_x_3) ;
.L_x_3:
        /*0070*/                   EXIT ;
""".splitlines()
    c = sc.count(listing)
    assert c["instructions"] == 8
    assert [(n, rcp) for _, n, rcp in c["loops"]] == [(2, 0), (5, 1)]


def test_ncu_regions_sums_the_samples_of_each_loop_and_the_barriers(tmp_path):
    """ncu_regions.py on a hand-written Nsight Compute source page: a loop is a backward branch, its
    samples and executed instructions are those of its body; barrier instructions are summed apart."""
    nr = load_script(BENCH / "probe", "ncu_regions")
    hdr = ["Address", "Source", "Warp Stall Sampling (All Samples)", "Instructions Executed", "stall_long_sb",
           "stall_barrier"]
    body = [("0x100", "MOV R1, c[0x0][0x28]", 1, 10, 0, 0),
            ("0x110", "MUFU.RCP R2, R3", 20, 100, 15, 0),
            ("0x120", "@!P0  BRA 0x110", 4, 100, 1, 0),
            ("0x130", "UCGABAR_WAIT", 25, 10, 0, 25),
            ("0x140", "BRA 0x150", 0, 10, 0, 0),
            ("0x150", "EXIT", 0, 10, 0, 0)]
    path = tmp_path / "p.csv"
    with open(path, "w", newline="") as fh:
        import csv
        w = csv.writer(fh)
        w.writerow(["Kernel Name", "k"])
        w.writerow(hdr)
        w.writerows(body)
    _, rows = nr.load(str(path))
    r = nr.regions(rows)
    assert r["samples"] == 50 and r["executed"] == 240 and r["barrier_samples"] == 25
    assert [(a, b, n, rcp, s, e) for a, b, n, rcp, s, e in r["loops"]] == [(1, 2, 2, 1, 24.0, 200.0)]
    assert nr.stalls(rows, 1, 2).startswith("long_sb 100%") and nr.stalls(rows, 0, 5).startswith("barrier 61%")
    assert nr.main([str(path)]) == 0


def test_cpu_perf_map_names_the_loaded_cpu_kernels():
    """cpu_perf_map.py writes perf's JIT map for this process: the step and the list build at nonzero
    addresses, each with a size, in the format perf reads (hex address, hex size, name)."""
    probe = load_script(BENCH / "probe", "cpu_perf_map")
    path = f"/tmp/perf-{os.getpid()}.map"
    assert probe.main(["--L", "8", "--steps", "5"]) == 0
    rows = [line.split() for line in open(path).read().splitlines()]
    os.remove(path)
    assert [r[2] for r in rows] == ["step_serial", "build_cells_serial"]
    assert all(int(r[0], 16) > 0 and int(r[1], 16) > 0 for r in rows)
