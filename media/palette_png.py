"""Stills and figures as 256-colour palette PNGs (media/README.md, **Size**): about a quarter of a
full-colour PNG of these pictures; particles and arrows are unchanged to the eye, colour bars show
faint steps.

    python media/palette_png.py FILE.png [FILE.png ...]      # in place
"""

import argparse

import numpy as np
from PIL import Image


def to_palette(image) -> Image.Image:
    """``image`` (a PIL image or an RGB/RGBA uint8 array) as a 256-colour palette image."""
    if isinstance(image, np.ndarray):
        image = Image.fromarray(image)
    return image.convert("RGB").quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)


def save(image, path) -> None:
    """Write ``image`` to ``path`` as an optimized palette PNG."""
    to_palette(image).save(path, optimize=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", help="PNG files, rewritten in place")
    for f in ap.parse_args(argv).files:
        save(Image.open(f), f)


if __name__ == "__main__":
    main()
