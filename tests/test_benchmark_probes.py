"""The GPU windows' probes (benchmarks/probe/drive_probe.py, benchmarks/probe/bits_ab.py,
benchmarks/diagram_gap.py) run end to end on the CPU at toy sizes, so that a broken script does not
cost a scarce GPU call; their own checks (the same bits across skins, across trees) can fail."""

import json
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
