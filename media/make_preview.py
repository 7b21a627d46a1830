"""The README's animated preview: the particle panel of a stored movie as a small animated WebP.

    python media/make_preview.py        # media/fig2-L80-t10000.mp4 -> media/preview-fig2-L80-t10000.webp
    python media/make_preview.py MOVIE.mp4 OUT.webp --every 3 --size 240 --quality 40 --crop left-half

The movies hold the particles on the left and the velocity field on the right; the preview keeps the
particle panel, every ``--every``-th frame, scaled to ``--size`` pixels wide. ``--crop`` picks the panel:
``left-half`` (the ``make_media.py`` movies, two panels and nothing else) or a pixel box
``LEFT,TOP,RIGHT,BOTTOM``; the default is the particle panel's axes box in the 1280 x 784 frames of
``make_movies_t10000.py`` (which add a title line and a Phi(t) strip). The result must stay under 2 MB
(checked; lower --size or --quality if not).
"""

import argparse
import os
import sys

import imageio
import numpy as np
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
LIMIT = 2_000_000
# the particle panel's axes box (frame lines included) in make_movies_t10000.py's 1280 x 784 frames
T10000_PANEL = (49, 54, 584, 588)


def parse_crop(text):
    """``"left-half"`` -> None; ``"L,T,R,B"`` -> a pixel box (ints, L < R, T < B)."""
    if text == "left-half":
        return None
    try:
        box = tuple(int(v) for v in text.split(","))
    except ValueError:
        box = ()
    if len(box) != 4 or not (0 <= box[0] < box[2] and 0 <= box[1] < box[3]):
        raise argparse.ArgumentTypeError(
            f"--crop must be 'left-half' or LEFT,TOP,RIGHT,BOTTOM in pixels with 0 <= LEFT < RIGHT and "
            f"0 <= TOP < BOTTOM, got {text!r}")
    return box


def panel_frames(movie, every, size, crop=None):
    """Every ``every``-th frame of ``movie`` cut to ``crop`` (a pixel box; None: the left half), as RGB
    images ``size`` pixels wide."""
    reader = imageio.get_reader(movie)
    fps = reader.get_meta_data().get("fps", 25.0)
    frames = []
    for k, frame in enumerate(reader):
        if k % every:
            continue
        h, w = frame.shape[:2]
        left, top, right, bottom = (0, 0, w // 2, h) if crop is None else crop
        if right > w or bottom > h:
            reader.close()
            sys.exit(f"make_preview: --crop {crop} lies outside the {w} x {h} frames of {movie}")
        panel = np.ascontiguousarray(frame[top:bottom, left:right])
        ph, pw = panel.shape[:2]
        frames.append(Image.fromarray(panel).resize((size, max(1, round(size * ph / pw))), Image.LANCZOS))
    reader.close()
    return frames, fps / every


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("movie", nargs="?", default=os.path.join(HERE, "fig2-L80-t10000.mp4"))
    ap.add_argument("out", nargs="?", default=os.path.join(HERE, "preview-fig2-L80-t10000.webp"))
    ap.add_argument("--every", type=int, default=3, help="keep every k-th frame (default 3)")
    ap.add_argument("--size", type=int, default=240, help="width of the preview in pixels (default 240)")
    ap.add_argument("--quality", type=int, default=40, help="WebP quality 0-100 (default 40)")
    ap.add_argument("--crop", type=parse_crop, default=T10000_PANEL,
                    help="'left-half' or LEFT,TOP,RIGHT,BOTTOM in pixels (default: the particle panel of "
                         "the make_movies_t10000.py frames, %s)" % ",".join(map(str, T10000_PANEL)))
    args = ap.parse_args(argv)
    if args.every < 1:
        ap.error(f"--every must be an integer >= 1, got {args.every}")
    if not 16 <= args.size <= 4096:
        ap.error(f"--size must be in 16..4096 pixels, got {args.size}")
    if not 0 <= args.quality <= 100:
        ap.error(f"--quality must be in 0..100, got {args.quality}")
    if not os.path.isfile(args.movie):
        ap.error(f"movie {args.movie!r} does not exist")
    frames, fps = panel_frames(args.movie, args.every, args.size, args.crop)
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
