"""The documentation site: it builds with warnings as errors, has an API page for every public name,
the notebooks' pages carry their figures, and the README's pictures exist and are sized for the web."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
NOTEBOOKS = ["01_state_point", "02_friction_ratio_instability", "03_analysis", "04_live_explorer"]


def _code(nb_path):
    nb = json.loads(nb_path.read_text())
    return ["".join(c["source"]) if isinstance(c["source"], list) else c["source"]
            for c in nb["cells"] if c["cell_type"] == "code"]


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_executed_copy_runs_the_notebooks_code_and_holds_figures(name):
    """docs/notebooks/NAME.ipynb is NAME.ipynb executed (python docs/refresh_notebooks.py): the same
    code cells, every one executed, and at least one PNG figure, kept small."""
    src, copy = ROOT / "notebooks" / f"{name}.ipynb", DOCS / "notebooks" / f"{name}.ipynb"
    assert copy.exists(), f"{copy} missing: run python docs/refresh_notebooks.py"
    assert _code(copy) == _code(src), f"{copy} is stale: run python docs/refresh_notebooks.py {src}"
    cells = [c for c in json.loads(copy.read_text())["cells"] if c["cell_type"] == "code"]
    assert all(c.get("execution_count") for c in cells), f"{copy}: not every code cell was executed"
    pngs = [o for c in cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert pngs, f"{copy}: no figure among the outputs"
    assert copy.stat().st_size < 1_500_000, f"{copy} is {copy.stat().st_size} bytes; keep stored outputs small"


def _readme_images():
    text = (ROOT / "README.md").read_text()
    return re.findall(r'<img[^>]*src="([^"]+)"', text) + re.findall(r"!\[[^\]]*\]\(([^)\s]+)", text)


def test_readme_opens_with_pictures_that_exist_and_are_small():
    text = (ROOT / "README.md").read_text()
    images = _readme_images()
    first_heading = text.index("\n## ")
    assert any(text.find(i) < first_heading for i in images), "the README's pictures come before its first section"
    for must in ("lanes", "buckling", "preview", "fig4"):
        assert any(must in i for i in images), f"the README shows no {must} picture"
    for i in images:
        path = ROOT / i
        assert path.is_file(), f"README picture {i} does not exist"
        assert path.stat().st_size <= 2_000_000, f"README picture {i} is over 2 MB"


@pytest.mark.slow
def test_site_builds_without_warnings_with_api_pages_and_notebook_figures(tmp_path):
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_nb")
    out = tmp_path / "html"
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           "-d", str(tmp_path / "doctrees"), str(DOCS), str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, f"sphinx failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    # an API entry for every public name of every public module
    import warplane
    from warplane import analysis, io, live, render, sweep
    from warplane.sweep import dask_runner

    api = (out / "api.html").read_text()
    missing = [f"{m.__name__}.{n}" for m in (warplane, analysis, render, live, io, sweep, dask_runner) for n in m.__all__
               if f'id="{m.__name__}.{n}"' not in api]
    assert not missing, f"no API entry for {missing}"
    # each notebook page carries its figures (images written next to the site) and the headline pages exist
    for name in NOTEBOOKS:
        page = (out / "notebooks" / f"{name}.html").read_text()
        imgs = re.findall(r'<img[^>]*src="([^"]+)"', page)
        assert imgs, f"the {name} page shows no figure"
        assert all((out / "notebooks" / i).resolve().is_file() for i in imgs), f"{name}: an image is missing"
    for page in ("index", "getting-started", "model", "cli", "reproduction", "performance", "live"):
        assert (out / f"{page}.html").is_file(), f"no {page} page"
    index = (out / "index.html").read_text()
    assert len(re.findall(r"<img", index)) >= 4, "the front page opens with the pictures"
