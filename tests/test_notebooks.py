"""The notebooks in notebooks/ run top to bottom on a fresh python3 kernel (CPU) without an error, and
show what their text says they show (checked on the kernel's variables and printed output).

Each notebook is executed with nbclient in a temporary working directory (so nothing it writes lands
in the repository).  The committed notebooks carry no outputs: they are executed fresh here.
"""

from __future__ import annotations

import pathlib
import re

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK_DIR = pathlib.Path(__file__).resolve().parent.parent / "notebooks"
EXPECTED = ("01_state_point.ipynb", "02_friction_ratio_instability.ipynb", "03_analysis.ipynb",
            "04_live_explorer.ipynb")
CELL_TIMEOUT_S = 300


def test_the_notebooks_are_present():
    found = sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb"))
    assert found == sorted(EXPECTED)


@pytest.mark.parametrize("name", EXPECTED)
def test_notebook_is_committed_without_outputs(name):
    nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
    nbformat.validate(nb)
    dirty = [i for i, c in enumerate(nb.cells)
             if c.cell_type == "code" and (c.get("outputs") or c.get("execution_count") is not None)]
    assert not dirty, f"{name}: code cells {dirty} carry outputs; clear them before committing"


# What each notebook shows, checked in its own kernel after its last cell (a cell appended to the
# in-memory copy only; the committed notebooks stay as they are).  The runs are seeded CPU float64 runs,
# bit for bit reproducible; the bounds leave room for other seeds' scatter (see each comment).
SHOWS = {
    "01_state_point.ipynb": """
floor = analysis.random_mixture_order_parameter(n_strip)
# Phi starts at the random-mixture floor (0.19 vs 0.196) and rises to lanes (0.60 +- 0.10 over t >= 75):
# above twice the floor, and the box flows (u_d = 1.78 = 0.45 V0; a jammed box has u_d ~ 0)
assert phi[0] < 1.5 * floor, (phi[0], floor)
assert phi[late].mean() > 2 * floor and phi[late].mean() > phi[0] + 2 * phi[late].std(), phi[late].mean()
assert rec["drift_velocity"][late].mean() > 0.25 * p.V0, rec["drift_velocity"][late].mean()
# the snapshot's numpy Phi is the device's
assert abs(analysis.order_parameter(snap) - sim.order_parameter()) < 1e-12
""",
    "02_friction_ratio_instability.ipynb": """
floor = analysis.random_mixture_order_parameter(base.N // round(base.L / base.sigma))
pm, ps = phi[late].mean(axis=0), phi[late].std(axis=0)
# isotropic friction: lanes (<Phi> = 0.60, twice the random floor 0.196); at a_y/a_x = 0.2 and 0 no
# lasting lanes: their <Phi> (0.39, 0.14) lies more than one std of Phi(t) at a_y/a_x = 1 (0.10) below it
assert ratios == [1.0, 0.5, 0.2, 0.0]
assert pm[0] > 2 * floor, pm
assert pm[2] < pm[0] - ps[0] and pm[3] < pm[0] - ps[0], (pm, ps)
# the flowing replicas heat up across the drive as a_y falls (<K_y>/N = 0.48, 0.85, 1.22 at 1, 0.5, 0.2);
# (the a_y = 0 replica of this seed stops flowing, u_d = 0, and is cold)
ky = Ky[late].mean(axis=0)
assert ky[0] < ky[1] < ky[2], ky
assert np.all(ud[late, :3].mean(axis=0) > 0.1 * base.V0), ud[late].mean(axis=0)
""",
    "03_analysis.ipynb": """
# Fig. 3: hot boundary layers between cold lanes moving at about +-V0 (T_A 2.98 vs 0.50, |<u>| 3.75)
assert profiles.temperature.max() > 3 * profiles.temperature[inside].mean()
assert np.nanmax(np.abs(profiles.mean_u)) > 0.8 * base.V0
# Fig. 6: C_yy anisotropic at a_y = 0, its first zero along x before the one along y (5.1 vs 6.8 sigma)
assert c_turb.first_zero_x < c_turb.first_zero_y, (c_turb.first_zero_x, c_turb.first_zero_y)
# eq. ene: Delta E matches the integrated rates to ~1e-4 of the work (measured 7e-5); dropping the
# house-keeping heat (a quarter of the work) would leave a residual of ~0.25 of it
assert abs(eb.residual) < 1e-3 * work, (eb.residual, work)
assert abs(eb.residual - float(np.sum(0.5 * np.diff(eb.time) * (eb.housekeeping_rate[1:]
                                                                + eb.housekeeping_rate[:-1])))) > 0.1 * work
""",
    "04_live_explorer.ipynb": """
# the explorer opened at V0 = 5, a_y/a_x = 1; the scripted switch to the Fig. 2 point reached the engine at
# the start of frame 11 (step 2000) and is logged there; the widget's status line shows the running values
assert ex.log == [{"event": "params", "step": 2000, "time": 2.0, "changes": {"friction_ratio": [1.0, 0.2]}}], ex.log
assert ex.sim.engine.params[0].friction_ratio == 0.2 and ex.params.V0 == 5.0 and ex.step == 4000
assert list(ex.series()["step"][[0, -1]]) == [0, 4000] and len(ex.series()["step"]) == 21
assert "a_y/a_x = 0.2" in view.status.value and not ex.playing
import os
from warplane.io import load_checkpoint
back = load_checkpoint("explorer.npz")
assert back.step == 4000 and back.params.friction_ratio == 0.2 and os.path.getsize("explorer.mp4") > 10_000
""",
}


def _printed(cell) -> str:
    return "".join(o.get("text", "") for o in cell.get("outputs", []) if o.get("output_type") == "stream")


@pytest.mark.slow
@pytest.mark.parametrize("name", EXPECTED)
def test_notebook_runs_top_to_bottom_and_shows_its_result(name, tmp_path):
    nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
    n_code = sum(c.cell_type == "code" for c in nb.cells)
    nb.cells.append(nbformat.v4.new_code_cell(SHOWS[name]))
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()    # raises CellExecutionError (with the cell's traceback) when a cell or a check fails
    ran = [c for c in nb.cells if c.cell_type == "code" and c.get("execution_count") is not None]
    assert len(ran) == n_code + 1
    if name == "03_analysis.ipynb":
        # the printed drift of the cumulative energy residual shrinks as dt is halved twice: by more
        # than the factor 4 of a first-order error (second order: 16; measured 0.424 -> 0.049)
        cell = next(c for c in nb.cells if c.cell_type == "code" and "for dt in (0.001" in c.source)
        rows = re.findall(r"^\s+(0\.\d+)\s+([-+]\d+\.\d+)", _printed(cell), flags=re.M)
        assert [float(d) for d, _ in rows] == [0.001, 0.0005, 0.00025], rows
        rates = [abs(float(r)) for _, r in rows]
        assert rates[0] > rates[1] > rates[2] and rates[0] > 4 * rates[2], rates
