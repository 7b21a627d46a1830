"""A Jupyter server on 127.0.0.1 and headless Debian chromium driven by Selenium, for the live
explorer's browser test (tests/test_live_browser.py) and the docs' still of the widget
(docs/make_live_still.py).  Nothing here reaches beyond this machine: the server listens on the
loopback address only, with a random token, and chromium runs with its background networking,
component updates and sync off, from an empty profile.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run",
                  "--disable-dev-shm-usage", "--window-size=1400,1600"]


def missing() -> str | None:
    """Why the browser test cannot run here (None: it can)."""
    for exe in ("chromium", "chromedriver"):
        if shutil.which(exe) is None:
            return f"{exe} is not installed (Debian: apt-get install -y chromium chromium-driver)"
    for mod in ("selenium", "notebook", "ipywidgets"):
        try:
            __import__(mod)
        except ImportError:
            return f"{mod} is not installed (pip install -e \".[test,live]\")"
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def jupyter_server(root: Path, timeout: float = 90.0):
    """Jupyter Notebook 7 serving ``root`` on 127.0.0.1; yields (base URL, token).  Its configuration,
    data and runtime files live in ``root/.jupyter-*``, so that no user setting applies."""
    root = Path(root)
    port, token = _free_port(), secrets.token_hex(16)
    env = dict(os.environ)
    for name in ("config", "data", "runtime"):
        d = root.parent / f"jupyter-{name}"
        d.mkdir(exist_ok=True)
        env[f"JUPYTER_{name.upper()}_DIR"] = str(d)
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parents[1])]
                                        + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    log = open(root.parent / "jupyter.log", "wb")
    proc = subprocess.Popen([sys.executable, "-m", "notebook", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
                             f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root}",
                             "--ServerApp.port_retries=0", "--JupyterNotebookApp.expose_app_in_browser=True",
                             "--LabApp.extension_manager=readonly",
                             "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]
                            + (["--allow-root"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []),
                            cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        end = time.monotonic() + timeout
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"the Jupyter server exited ({proc.returncode}): "
                                   f"{(root.parent / 'jupyter.log').read_text()[-2000:]}")
            try:
                with urllib.request.urlopen(f"{url}/api/status?token={token}", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > end:
                raise RuntimeError(f"the Jupyter server did not answer within {timeout:g} s")
            time.sleep(0.3)
        yield url, token
    finally:
        proc.terminate()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


@contextlib.contextmanager
def chromium(profile: Path):
    """Headless chromium (Debian's, with its chromedriver) under Selenium, an empty profile in ``profile``."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = Path(profile)
    profile.mkdir(parents=True, exist_ok=True)
    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium")
    for flag in CHROMIUM_FLAGS + [f"--user-data-dir={profile}"]:
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path=shutil.which("chromedriver")), options=opts)
    try:
        yield driver
    finally:
        driver.quit()


def wait_for(driver, condition, timeout: float, what: str):
    """``condition(driver)`` polled until truthy (returned), else ``AssertionError`` naming ``what``."""
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        try:
            value = condition(driver)
            if value:
                return value
        except Exception as err:      # an element not there yet, a stale one
            last = err
        time.sleep(0.25)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}" + (f" (last error: {last!r})" if last else ""))


def open_and_run_all(driver, url: str, token: str, notebook: str, timeout: float = 240.0):
    """Open ``notebook`` in Notebook 7, wait for its kernel, run all cells; returns the explorer's root element."""
    from selenium.webdriver.common.by import By

    driver.get(f"{url}/notebooks/{notebook}?token={token}")
    wait_for(driver, lambda d: d.execute_script(
        "const a = window.jupyterapp; if (!a) return false;"
        "const w = a.shell.currentWidget; return !!(w && w.sessionContext && w.sessionContext.session"
        " && w.sessionContext.session.kernel && w.sessionContext.session.kernel.connectionStatus === 'connected'"
        " && w.sessionContext.session.kernel.status === 'idle');"), 120, "the notebook's kernel to start")
    driver.execute_script("window.jupyterapp.commands.execute('notebook:run-all-cells');")
    return wait_for(driver, lambda d: d.find_element(By.CSS_SELECTOR, ".warplane-explorer img"), timeout,
                    "the explorer widget to appear")


def status(driver) -> dict | None:
    """The explorer's status line: what the running system reports (step, V0, a_y/a_x, a_x), read in one
    script (the line is rewritten after every frame); None while it is not shown."""
    got = driver.execute_script(
        "const el = document.querySelector('.warplane-explorer .warplane-status'); if (!el) return null;"
        "return [el.dataset.step, el.dataset.v0, el.dataset.frictionRatio, el.dataset.ax, el.textContent];")
    if got is None:
        return None
    return {"step": int(got[0]), "V0": float(got[1]), "friction_ratio": float(got[2]), "ax": float(got[3]),
            "text": got[4]}


def button(driver, name: str):
    from selenium.webdriver.common.by import By

    return driver.find_element(By.XPATH, f"//div[contains(@class,'warplane-explorer')]//button[normalize-space()='{name}']")


def slider_handle(driver, label: str):
    from selenium.webdriver.common.by import By

    box = driver.find_element(By.XPATH, f"//div[contains(@class,'warplane-explorer')]//div[contains(@class,'widget-slider')]"
                                        f"[.//label[normalize-space()='{label}']]")
    return box, box.find_element(By.CSS_SELECTOR, ".noUi-handle")
