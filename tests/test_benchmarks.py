"""The maintained benchmark scripts at toy sizes on the CPU, so that a broken script is found here and
not on a GPU machine: the shell scripts parse, the A/B benchmarks import the tree that PYTHONPATH names,
compare_points.py tells equal sweeps from changed ones."""

import json
from pathlib import Path

import pytest
from scripts import load_script

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def test_the_gpu_shell_scripts_parse(tmp_path):
    """Every shell script under benchmarks/ and media/ parses (bash -n): a syntax error is found here, not
    on a GPU machine; and the check itself rejects a broken script."""
    import subprocess

    scripts = sorted(BENCH.glob("*.sh")) + sorted((BENCH.parent / "media").rglob("*.sh"))
    assert len(scripts) >= 3
    for s in scripts:
        r = subprocess.run(["bash", "-n", str(s)], capture_output=True, text=True)
        assert r.returncode == 0, f"{s}: {r.stderr}"
    broken = tmp_path / "broken.sh"
    broken.write_text("if true; then\n  echo unfinished\n")
    assert subprocess.run(["bash", "-n", str(broken)], capture_output=True).returncode != 0


@pytest.mark.parametrize("script", ["bench_engine.py"])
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
