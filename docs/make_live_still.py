"""The still of the live explorer on the docs site (docs/_static/live-explorer.png), taken in a browser.

    python docs/make_live_still.py [--out docs/_static/live-explorer.png]     # CPU, about 2 minutes

Needs what the browser test needs (pip install -e ".[test,live]", Debian's chromium + chromium-driver).
It starts a Jupyter server on 127.0.0.1 (tests/browser.py), opens a small notebook in headless chromium
that shows the explorer at L = 40, V0 = 5, a_y/a_x = 1 and steps it from code (``Explorer.advance``:
the same frames as playing, drawn in the widget as they come) until lanes have formed (t = 250), then
turns a_y/a_x to 0.2 (the Fig. 2 point) and steps on to t = 300 (the lanes breaking up), and takes a screenshot of the widget,
scaled to at most 900 px wide and stored with a 256-colour palette.
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import browser  # noqa: E402

SPF = 1000
LANES, BUCKLE = 250, 50       # frames of SPF steps: t = 250 at a_y/a_x = 1, then 50 at 0.2
CELLS = [
    """import warplane as wl
from warplane.live import explore
sim = wl.Simulation(wl.Params(L=40.0, V0=5.0, friction_ratio=1.0), seed=0)
view = explore(sim, steps_per_frame=%d)
view""" % SPF,
    """ex = view.explorer
ex.advance(%d)
ex.set_params(friction_ratio=0.2)
ex.advance(%d)""" % (LANES, BUCKLE),
]


def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "_static" / "live-explorer.png"))
    ap.add_argument("--width", type=int, default=900, help="largest width of the stored picture, px")
    a = ap.parse_args(argv)
    why = browser.missing()
    if why:
        raise SystemExit(f"cannot take the still: {why}")
    from PIL import Image

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        work = tmp / "work"
        work.mkdir()
        nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in CELLS],
                                      metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                               "language": "python"}})
        nbformat.write(nb, work / "still.ipynb")
        with browser.jupyter_server(work) as (url, token), browser.chromium(tmp / "profile") as d:
            browser.open_and_run_all(d, url, token, "still.ipynb")
            end = (LANES + BUCKLE) * SPF
            browser.wait_for(d, lambda d: (browser.status(d) or {}).get("step") == end, 600, f"step {end}")
            widget = d.find_element("css selector", ".warplane-explorer")
            d.execute_script("arguments[0].scrollIntoView({block: 'start'});", widget)
            png = widget.screenshot_as_png
    im = Image.open(io.BytesIO(png)).convert("RGB")
    if im.width > a.width:
        im = im.resize((a.width, round(im.height * a.width / im.width)), Image.LANCZOS)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    im.quantize(256).save(out, optimize=True)
    print(f"{out}: {im.width} x {im.height} px, {out.stat().st_size // 1024} kB")
    return out


if __name__ == "__main__":
    main()
