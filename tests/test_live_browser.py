"""The live explorer as a user meets it: a Jupyter server started here on 127.0.0.1, headless Debian
chromium under Selenium opens notebooks/04_live_explorer.ipynb, runs all its cells, presses play, and
checks that the picture changes between two screenshots and that dragging the a_y/a_x slider changes
the running system (the status line is written from the engine's parameters after each frame)."""

from __future__ import annotations

import io
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

import browser

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "04_live_explorer.ipynb"
WHY_NOT = browser.missing()


def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


@pytest.mark.slow
@pytest.mark.skipif(WHY_NOT is not None, reason=WHY_NOT or "")
def test_the_notebook_runs_in_chromium_and_the_slider_turns_the_running_system(tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains

    work = tmp_path / "work"
    work.mkdir()
    shutil.copy(NOTEBOOK, work / NOTEBOOK.name)
    with browser.jupyter_server(work) as (url, token), browser.chromium(tmp_path / "profile") as d:
        try:
            img = browser.open_and_run_all(d, url, token, NOTEBOOK.name)
            # the notebook's own cells: 20 frames of 200 steps, the switch to a_y/a_x = 0.2 at step 2000
            browser.wait_for(d, lambda d: browser.status(d)["step"] == 4000, 180, "the notebook's cells to finish")
            assert browser.status(d)["friction_ratio"] == 0.2
            browser.wait_for(d, lambda d: (work / "explorer.mp4").is_file(), 120, "the notebook's last cell")
            d.execute_script("arguments[0].scrollIntoView({block: 'start'});", img)
            shot1 = img.screenshot_as_png
            browser.button(d, "play").click()
            browser.wait_for(d, lambda d: browser.status(d)["step"] >= 4000 + 5 * 200, 60, "playing to step")
            shot2 = img.screenshot_as_png
            a, b = _pixels(shot1), _pixels(shot2)
            assert a.shape == b.shape and a.shape[0] > 100 and a.shape[1] > 300, (a.shape, b.shape)
            changed = np.mean(np.abs(a - b).max(axis=2) > 40)
            assert changed > 0.02, f"only {changed:.4f} of the pixels changed between the two screenshots"

            # drag the a_y/a_x handle to the right (0 .. 2 over the track); released, the value goes to
            # the kernel, which applies it at the start of the next frame
            box, handle = browser.slider_handle(d, "a_y/a_x")
            d.execute_script("arguments[0].scrollIntoView({block: 'center'});", box)
            before = browser.status(d)
            assert before["friction_ratio"] == 0.2
            ActionChains(d).click_and_hold(handle).move_by_offset(120, 0).release().perform()
            st = browser.wait_for(d, lambda d: (lambda s: s if s["friction_ratio"] != 0.2 else None)(browser.status(d)),
                                  60, "the running system to take the new a_y/a_x")
            assert 0.3 < st["friction_ratio"] <= 2.0, st
            readout = box.find_element("css selector", ".widget-readout").text
            assert float(readout) == pytest.approx(st["friction_ratio"], abs=0.005), (readout, st)
            later = browser.wait_for(d, lambda d: (lambda s: s if s["step"] >= st["step"] + 3 * 200 else None)(
                browser.status(d)), 60, "more frames at the new a_y/a_x")
            assert later["friction_ratio"] == st["friction_ratio"] and "[playing]" in later["text"]
            log = d.find_element("css selector", ".warplane-explorer .warplane-log").text
            assert "a_y/a_x 0.2 →" in log, log
            still = os.environ.get("WARPLANE_LIVE_STILL")   # docs/make_live_still.py: the widget as a picture
            browser.button(d, "pause").click()
            browser.wait_for(d, lambda d: "[paused]" in browser.status(d)["text"], 30, "the pause")
            stopped = browser.status(d)["step"]
            if still:
                widget = d.find_element("css selector", ".warplane-explorer")
                d.execute_script("arguments[0].scrollIntoView({block: 'start'});", widget)
                Path(still).write_bytes(widget.screenshot_as_png)
            assert browser.status(d)["step"] == stopped
        except Exception:
            d.save_screenshot(str(tmp_path / "failure.png"))
            raise
