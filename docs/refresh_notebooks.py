"""Execute the notebooks and store the executed copies, images sized for the web, in docs/notebooks/.

    python docs/refresh_notebooks.py              # all three (CPU, about two minutes)
    python docs/refresh_notebooks.py notebooks/01_state_point.ipynb

notebooks/ holds the notebooks without outputs (what users open and the test suite executes,
tests/test_notebooks.py); docs/notebooks/ holds their executed copies, which the documentation site
renders (``nb_execution_mode = "off"`` in docs/conf.py). tests/test_docs.py checks that every copy's
code is its source's, so a changed notebook needs this script run again. PNG outputs wider than ``MAX_WIDTH`` pixels are scaled down and every PNG is re-encoded with
a 256-colour palette, which keeps each notebook well under a megabyte.
"""

import base64
import glob
import io
import os
import sys
import tempfile

import nbformat
from nbclient import NotebookClient
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
NOTEBOOKS = os.path.join(HERE, "..", "notebooks")
EXECUTED = os.path.join(HERE, "notebooks")
MAX_WIDTH = 720


def shrink_png(data: str) -> str:
    """A base64 PNG scaled to at most MAX_WIDTH pixels wide and quantized to 256 colours."""
    im = Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB")
    if im.width > MAX_WIDTH:
        im = im.resize((MAX_WIDTH, round(im.height * MAX_WIDTH / im.width)), Image.LANCZOS)
    buf = io.BytesIO()
    im.quantize(256).save(buf, format="PNG", optimize=True)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def refresh(path: str, timeout: int = 900) -> int:
    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory() as work:  # what a notebook writes does not land in the repository
        NotebookClient(nb, timeout=timeout, kernel_name="python3",
                       resources={"metadata": {"path": work}}).execute()
    n_png = 0
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if "image/png" in data:
                data["image/png"] = shrink_png(data["image/png"])
                n_png += 1
    out = os.path.join(EXECUTED, os.path.basename(path))
    os.makedirs(EXECUTED, exist_ok=True)
    nbformat.write(nb, out + ".part")
    os.replace(out + ".part", out)
    return out, n_png


def main(argv=None):
    paths = (argv if argv is not None else sys.argv[1:]) or sorted(glob.glob(os.path.join(NOTEBOOKS, "*.ipynb")))
    for p in paths:
        out, n = refresh(p)
        print(f"{os.path.relpath(out)}: {n} figures, {os.path.getsize(out) / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
