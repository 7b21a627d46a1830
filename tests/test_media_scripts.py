"""media/make_preview.py (the README's animated preview) and make_media.py's argument checks."""

from pathlib import Path

import numpy as np
import pytest
from scripts import load_script

MEDIA = Path(__file__).resolve().parents[1] / "media"


def load(name):
    return load_script(MEDIA, name)


def _movie(path, n=6, h=96, w=192):
    """A small test movie: red left half, blue right half, a white box at rows 16:48, cols 112:176 with
    a black mark that moves 8 px a frame along its top (frames must differ: WebP merges equal ones)."""
    import imageio.v2 as imageio
    frame = np.zeros((h, w, 3), np.uint8)
    frame[:, : w // 2] = (220, 20, 20)
    frame[:, w // 2:] = (20, 20, 220)
    frame[16:48, 112:176] = 255
    with imageio.get_writer(path, fps=10, macro_block_size=16) as wr:
        for k in range(n):
            f = frame.copy()
            f[16:24, 112 + 8 * k:120 + 8 * k] = 0
            wr.append_data(f)


def test_parse_crop_names_the_option_and_the_rule():
    mp = load("make_preview")
    assert mp.parse_crop("left-half") is None
    assert mp.parse_crop("1,2,30,40") == (1, 2, 30, 40)
    for bad in ["1,2,3", "5,0,5,10", "0,9,10,3", "a,b,c,d", "-1,0,4,4"]:
        with pytest.raises(Exception, match="--crop must be"):
            mp.parse_crop(bad)


def test_preview_cuts_the_box_or_the_left_half(tmp_path):
    from PIL import Image, ImageSequence
    mp = load("make_preview")
    movie = tmp_path / "m.mp4"
    _movie(movie)
    # a pixel box: the white rectangle only, every second frame, 64 px wide
    out = tmp_path / "box.webp"
    mp.main([str(movie), str(out), "--every", "2", "--size", "64", "--crop", "112,16,176,48", "--quality", "90"])
    frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(Image.open(out))]
    assert len(frames) == 3 and frames[0].shape == (32, 64, 3)
    assert frames[0][12:-4, 4:-4].min() > 200                        # white below the mark
    assert frames[0][1:6, 1:7].mean() < 60 and frames[1][1:6, 17:23].mean() < 60   # the mark: frames 0, 2
    assert frames[0][1:6, 17:23].mean() > 200
    # the left half: red, the full height, aspect kept
    out2 = tmp_path / "half.webp"
    mp.main([str(movie), str(out2), "--size", "48", "--crop", "left-half", "--quality", "90"])
    f0 = np.asarray(Image.open(out2).convert("RGB"))
    assert f0.shape == (48, 48, 3)
    r, g, b = f0[8:-8, 8:-8].reshape(-1, 3).mean(0)
    assert r > 150 and b < 80


def test_preview_refuses_a_box_outside_the_frames(tmp_path):
    mp = load("make_preview")
    movie = tmp_path / "m.mp4"
    _movie(movie, n=2)
    with pytest.raises(SystemExit, match="lies outside"):
        mp.main([str(movie), str(tmp_path / "x.webp"), "--crop", "0,0,400,50"])
    assert not (tmp_path / "x.webp").exists()


def test_preview_checks_its_options_first(tmp_path, capsys):
    mp = load("make_preview")
    movie = tmp_path / "m.mp4"
    _movie(movie, n=2)
    for args, msg in [(["--every", "0"], "--every must be"), (["--size", "4"], "--size must be"),
                      (["--quality", "101"], "--quality must be")]:
        with pytest.raises(SystemExit):
            mp.main([str(movie), str(tmp_path / "x.webp"), *args])
        assert msg in capsys.readouterr().err
    with pytest.raises(SystemExit):
        mp.main([str(tmp_path / "missing.mp4"), str(tmp_path / "x.webp")])
    assert "does not exist" in capsys.readouterr().err


def test_make_media_checks_crf_before_running(capsys):
    mm = load("make_media")
    with pytest.raises(SystemExit):
        mm.main(["lanes", "--crf", "60"])
    assert "--crf must be in 0..51" in capsys.readouterr().err


def test_palette_png_keeps_an_image_of_few_colours_exactly(tmp_path):
    from PIL import Image
    pp = load("palette_png")
    img = np.zeros((40, 60, 3), np.uint8)
    img[:, :20] = (220, 20, 20)
    img[:, 20:40] = (255, 255, 255)
    img[10:30, 45:55] = (8, 48, 107)
    pp.save(img, tmp_path / "a.png")
    back = Image.open(tmp_path / "a.png")
    assert back.mode == "P" and np.array_equal(np.asarray(back.convert("RGB")), img)
    Image.fromarray(img).save(tmp_path / "b.png")                  # full colour, rewritten in place
    pp.main([str(tmp_path / "b.png")])
    assert Image.open(tmp_path / "b.png").mode == "P"
    assert np.array_equal(np.asarray(Image.open(tmp_path / "b.png").convert("RGB")), img)
