"""docs/performance.md's tables are what benchmarks/performance_tables.py draws from benchmarks/results.csv:
the page agrees with the file, a changed figure makes the check fail, a plan row reaches its section,
and a file without the expected columns is refused."""

import csv
import shutil
from pathlib import Path

import pytest
from scripts import load_script

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "performance.md"
RESULTS = ROOT / "benchmarks" / "results.csv"


@pytest.fixture(scope="module")
def tables():
    return load_script(ROOT / "benchmarks", "performance_tables")


def _copy(tmp_path):
    page, results = tmp_path / "performance.md", tmp_path / "results.csv"
    shutil.copy(PAGE, page)
    shutil.copy(RESULTS, results)
    return page, results


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _write(path, rows):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def test_the_page_holds_the_tables_the_results_file_gives(tables):
    page = PAGE.read_text()
    assert tables.update(page, tables.render(tables.load(RESULTS))) == page, \
        "docs/performance.md is stale: run python benchmarks/performance_tables.py"
    assert tables.main(["--check"]) == 0
    for name in tables.BLOCKS:
        assert page.count(tables.BEGIN.format(name=name)) == 1 and page.count(tables.END.format(name=name)) == 1
    assert len(page.splitlines()) <= 400


def test_the_current_figures_come_from_rows_tagged_current(tables):
    rows = tables.load(RESULTS)
    current = [r for r in rows if "current" in r["tables"].split()]
    devices = {r["device"] for r in current}
    assert any(d.startswith("NVIDIA H100") for d in devices) and any(d.startswith("CPU") for d in devices)
    block = tables.block_current(rows)
    groups: dict = {}
    for r in current:
        if r["metric"] == "us_per_step" and r["case"] in ("single", "ensemble"):
            groups.setdefault((r["device"], r["replicas"], r["path"], r["precision"], r["N"]), []).append(float(r["value"]))
    for key, values in groups.items():   # each system's range over its current rows
        assert tables._range(values) in block, key


def test_a_changed_figure_makes_the_check_fail(tables, tmp_path, capsys):
    page, results = _copy(tmp_path)
    rows = _rows(results)
    row = next(r for r in rows if "current" in r["tables"].split() and r["metric"] == "us_per_step")
    row["value"] = str(float(row["value"]) * 2)
    _write(results, rows)
    args = ["--results", str(results), "--page", str(page)]
    assert tables.main(args + ["--check"]) == 1
    assert "stale" in capsys.readouterr().err
    assert tables.main(args) == 0 and tables.main(args + ["--check"]) == 0
    assert page.read_text() != PAGE.read_text()


def test_a_plan_row_reaches_the_plan_section(tables, tmp_path):
    page, results = _copy(tmp_path)
    rows = _rows(results)
    plan = dict(rows[0], date="2027-01-01", commit="abc1234", device="NVIDIA H100 80GB HBM3", case="plan", N="6400",
                replicas="4", path="blocks", precision="float32", metric="us_per_step", value="4.25", unit="us",
                baseline="", baseline_value="", variant="chosen", tables="", command="python benchmarks/bench_engine.py",
                source="blob 0123456789ab (plan.json)", note="flowing state")
    _write(results, rows + [plan])
    assert "2027-01-01" not in tables.block_plan(tables.load(RESULTS))
    assert tables.main(["--results", str(results), "--page", str(page)]) == 0
    text = page.read_text()
    section = text[text.index(tables.BEGIN.format(name="plan")):text.index(tables.END.format(name="plan"))]
    # a pivot a (device, date, N, replicas): the graph and blocks columns, the plan's own timing
    assert "| H100 | 2027-01-01 | abc1234 | 6400 | 4 | - | 4.25 | - | - | - |" in section
    auto = dict(plan, path="auto", value="4.30", variant="plan: blocks")
    _write(results, rows + [plan, auto])
    assert tables.main(["--results", str(results), "--page", str(page)]) == 0
    text = page.read_text()
    section = text[text.index(tables.BEGIN.format(name="plan")):text.index(tables.END.format(name="plan"))]
    assert "| H100 | 2027-01-01 | abc1234 | 6400 | 4 | - | 4.25 | 4.30 (blocks) | 1.012 | 5.95e+09 |" in section


def test_a_results_file_without_its_columns_or_with_a_bad_value_is_refused(tables, tmp_path):
    _, results = _copy(tmp_path)
    rows = _rows(results)
    _write(results, [{k: v for k, v in r.items() if k != "source"} for r in rows])
    with pytest.raises(ValueError, match="columns"):
        tables.load(results)
    rows[0]["value"] = "fast"
    _write(results, rows)
    with pytest.raises(ValueError):
        tables.load(results)
    rows[0]["value"], rows[0]["source"] = "1.0", ""
    _write(results, rows)
    with pytest.raises(ValueError, match="required"):
        tables.load(results)
