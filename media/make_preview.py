"""The README's animated preview: the particle panel of a stored movie as a small animated WebP.

    python media/make_preview.py                       # media/buckling-L80.mp4 -> media/preview-buckling-L80.webp
    python media/make_preview.py MOVIE.mp4 OUT.webp --every 3 --size 240 --quality 40

The movies (``make_media.py``) hold two panels side by side, particles on the left and the velocity
field on the right; the preview keeps the left (particle) panel, every ``--every``-th frame, scaled to
``--size`` pixels square. The result must stay under 2 MB (checked; lower --size or --quality if not).
"""

import argparse
import os
import sys

import imageio
import numpy as np
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
LIMIT = 2_000_000


def panel_frames(movie, every, size):
    """The left half of every ``every``-th frame of ``movie``, as size x size RGB images."""
    reader = imageio.get_reader(movie)
    fps = reader.get_meta_data().get("fps", 25.0)
    frames = []
    for k, frame in enumerate(reader):
        if k % every:
            continue
        h, w = frame.shape[:2]
        left = np.ascontiguousarray(frame[:, : w // 2])
        frames.append(Image.fromarray(left).resize((size, size * h // (w // 2)), Image.LANCZOS))
    reader.close()
    return frames, fps / every


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("movie", nargs="?", default=os.path.join(HERE, "buckling-L80.mp4"))
    ap.add_argument("out", nargs="?", default=os.path.join(HERE, "preview-buckling-L80.webp"))
    ap.add_argument("--every", type=int, default=3, help="keep every k-th frame (default 3)")
    ap.add_argument("--size", type=int, default=240, help="width of the preview in pixels (default 240)")
    ap.add_argument("--quality", type=int, default=40, help="WebP quality 0-100 (default 40)")
    args = ap.parse_args(argv)
    frames, fps = panel_frames(args.movie, args.every, args.size)
    tmp = args.out + ".part.webp"
    frames[0].save(tmp, save_all=True, append_images=frames[1:], duration=int(round(1000 / fps)), loop=0,
                   quality=args.quality, method=6)
    size = os.path.getsize(tmp)
    if size > LIMIT:
        os.unlink(tmp)
        sys.exit(f"make_preview: {args.out} would be {size} bytes (> {LIMIT}); lower --size or --quality")
    os.replace(tmp, args.out)
    print(f"{args.out}: {len(frames)} frames at {fps:.1f} fps, {args.size} px, {size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
