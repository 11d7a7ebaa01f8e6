"""`panomap view` and `map --view` in a real headless Chromium (Debian's, driven by its
chromedriver through Selenium; `make test` installs both): the page loads, shows the road and
building colours, and the class toggle, the panoptic switch and the car picking work.

Set PANOMAP_VIEWER_SHOT=path.png to keep a full-window screenshot (docs/img/viewer.png is one).
"""

from __future__ import annotations

import io
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from panomap.io.labels import TRAIN_COLORS_RGB

pytestmark = pytest.mark.slow  # a headless Chromium per module: `make test` runs it
ROAD, BUILDING = 9, 13
PANOMAP = [sys.executable, "-m", "panomap.cli"]


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    assert chromium and driver, "Debian's chromium and chromium-driver are missing: `make browser`"
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--use-gl=swiftshader",
                "--enable-unsafe-swiftshader", "--disable-gpu", "--disable-quic",
                "--no-first-run", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--window-size=1200,800",
                f"--user-data-dir={tmp_path_factory.mktemp('chromium')}"):
        opts.add_argument(arg)
    drv = webdriver.Chrome(service=Service(driver), options=opts)
    yield drv
    drv.quit()


# Hang guards, not speed limits: the suite has to pass beside two CPU burners, where a command's
# start or its clean stop after Ctrl-C can take minutes.
HANG_S = 300.0


def _ctrl_c_works() -> None:
    """The child's SIGINT as on a terminal. A suite started in the background by a script (`make
    test &`, nohup) inherits SIGINT ignored, and Python then never raises KeyboardInterrupt: the
    commands could not be stopped with Ctrl-C, and these tests hung until their guards."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(argv: list[str], pattern: str) -> tuple[subprocess.Popen, str]:
    """Run a panomap command until it prints a URL matching ``pattern``. A thread keeps reading
    its output into ``proc.lines`` (None at the end): a pipe nobody reads fills up, and a
    process blocked writing to it cannot stop on Ctrl-C."""
    proc = subprocess.Popen([*PANOMAP, *argv], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env={**os.environ, "COLUMNS": "200"},
                            preexec_fn=_ctrl_c_works)
    proc.lines = queue.Queue()

    def pump() -> None:
        for line in proc.stdout:
            proc.lines.put(line)
        proc.lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    seen = []
    while (line := proc.lines.get(timeout=HANG_S)) is not None:
        seen.append(line)
        m = re.search(pattern + r"\s*(http://\S+/)", line)
        if m:
            return proc, m.group(1)
    proc.wait()
    raise AssertionError(f"{argv} exited ({proc.returncode}) without printing a URL: "
                         f"{''.join(seen)[-2000:]}")


def _wait_line(proc: subprocess.Popen, prefix: str) -> None:
    """Wait until the command prints a line starting with ``prefix``."""
    while (line := proc.lines.get(timeout=HANG_S)) is not None:
        if line.startswith(prefix):
            return
    raise AssertionError(f"the command exited ({proc.wait()}) before printing {prefix!r}")


def _stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> int:
    proc.send_signal(sig)  # Ctrl-C, or `kill`'s SIGTERM: the commands stop cleanly on both
    try:
        return proc.wait(timeout=HANG_S)
    finally:
        proc.kill()


def _wait_ready(drv, timeout_s: float = HANG_S) -> str:
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(drv, timeout_s).until(
        lambda d: d.execute_script("return document.body.dataset.ready"))
    return drv.execute_script("return document.body.dataset.ready")


def _canvas(drv) -> np.ndarray:
    """The 3D view only (the legend's swatches would match the colours on their own)."""
    from PIL import Image
    from selenium.webdriver.common.by import By

    png = drv.find_element(By.CSS_SELECTOR, "#view canvas").screenshot_as_png
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)


def _share(img: np.ndarray, train_id: int, tol: int = 12) -> float:
    """Share of pixels showing a class's exact colour (up-facing faces are drawn unshaded)."""
    rgb = TRAIN_COLORS_RGB[train_id].astype(np.int16)
    return float((np.abs(img - rgb).max(axis=2) <= tol).mean())


def _shaded_share(img: np.ndarray, train_id: int, tol: float = 12) -> float:
    """Share of pixels showing a class's colour under the page's fixed light (walls are the
    colour times 0.4-1; buildings show mostly walls from the street)."""
    rgb = TRAIN_COLORS_RGB[train_id].astype(np.float64)
    p = img.astype(np.float64)
    s = p @ rgb / (rgb @ rgb)
    near = np.abs(p - s[..., None] * rgb).max(axis=2) <= tol
    return float((near & (s >= 0.4) & (s <= 1.05)).mean())


def _changed(a: np.ndarray, b: np.ndarray) -> int:
    return int((np.abs(a - b).max(axis=2) > 30).sum())


def _click(drv, element_id: str) -> None:
    from selenium.webdriver.common.by import By

    drv.find_element(By.ID, element_id).click()


@pytest.fixture(scope="module")
def served(viewer_run, tiny_city):
    proc, url = _start(["view", str(viewer_run), "--port", "0", "--gt",
                        str(tiny_city / "ground_truth")], "panomap viewer:")
    yield url
    assert _stop(proc) == 0


def test_page_shows_the_map_and_its_layers_switch(browser, served):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    browser.get(served)
    assert _wait_ready(browser) == "scene"
    if os.environ.get("PANOMAP_VIEWER_SHOT"):
        browser.save_screenshot(os.environ["PANOMAP_VIEWER_SHOT"])
    base = _canvas(browser)
    white = float((base.min(axis=2) >= 250).mean())
    assert white < 0.9, "the view is blank"
    assert _share(base, ROAD) > 0.02 and _shaded_share(base, BUILDING) > 0.002

    _click(browser, f"cls-{ROAD}")  # the legend's toggle hides the road
    no_road = _canvas(browser)
    assert _share(no_road, ROAD) < 0.05 * _share(base, ROAD)
    _click(browser, f"cls-{ROAD}")
    assert _changed(_canvas(browser), base) < 50

    _click(browser, "base-panoptic")  # completed cars in their own colours
    panoptic = _canvas(browser)
    assert _changed(panoptic, base) > 200
    _click(browser, "cars-observed")  # the cars' observed points instead
    assert _changed(_canvas(browser), panoptic) > 100
    _click(browser, "cars-completed")

    # Hovering a completed car names it, with its point count and fit error.
    car = browser.execute_script("return window.panomap.state.manifest.cars[0]")
    x, y = browser.execute_script(f"return window.panomap.carScreen({car['id']})")
    canvas = browser.find_element(By.CSS_SELECTOR, "#view canvas")
    w, h = canvas.rect["width"], canvas.rect["height"]
    ActionChains(browser).move_to_element_with_offset(
        canvas, int(x - w / 2), int(y - h / 2)).perform()
    info = browser.find_element(By.ID, "info").text
    assert info.startswith(f"car {car['id']}: {car['points']:,} points, fit error"), info

    _click(browser, "colour-error")  # distance to the ground truth on the fixed bar
    error = _canvas(browser)
    assert _changed(error, panoptic) > 1000
    assert browser.find_element(By.ID, "colourbar").is_displayed()
    _click(browser, "colour-confidence")  # the mesh's per-vertex confidence instead
    assert _changed(_canvas(browser), error) > 1000
    assert browser.find_element(By.ID, "confidencebar").is_displayed()


def test_export_opens_offline(browser, viewer_run, tmp_path):
    out = tmp_path / "page.html"
    subprocess.run([*PANOMAP, "view", str(viewer_run), "--export", str(out)], check=True,
                   capture_output=True)
    browser.get(out.as_uri())  # no server runs for this one
    assert _wait_ready(browser) == "scene"
    img = _canvas(browser)
    assert _share(img, ROAD) > 0.02 and _shaded_share(img, BUILDING) > 0.002


def test_map_view_shows_the_map_growing(browser, tiny_city, viewer_run, tmp_path):
    import json

    from panomap.config import dump_config, load_config, with_overrides

    cfg = tmp_path / "fast.yaml"
    dump_config(with_overrides(load_config(viewer_run / "config.yaml"), "live test",
                               train={"final_iterations": 10}), cfg)
    run = tmp_path / "live"
    proc, url = _start(["map", str(tiny_city), "--config", str(cfg), "--out", str(run), "-q",
                        "--view", "--view-every", "1", "--port", "0"], "live view:")
    try:
        browser.get(url)
        assert _wait_ready(browser) in ("empty", "scene")
        _wait_line(proc, "training done")  # training goes on while the page is open
        deadline = time.monotonic() + HANG_S  # the page polls every 1.5 s
        while time.monotonic() < deadline and browser.execute_script(
                "return window.panomap.state.manifest.live_done") is not True:
            time.sleep(0.5)
        m = browser.execute_script("return window.panomap.state.manifest")
        assert m["live_done"] is True and m["semantic"]["faces"] > 100
        assert m["trajectory"]["keyframes"] == 4 and len(m["loss"]["iteration"]) > 10
        if os.environ.get("PANOMAP_VIEWER_SHOT"):
            shot = Path(os.environ["PANOMAP_VIEWER_SHOT"])
            browser.save_screenshot(str(shot.with_name(shot.stem + "_live.png")))
        live_img = _canvas(browser)
        assert _share(live_img, ROAD) > 0.005 and float((live_img.min(axis=2) >= 250).mean()) < 0.95
    finally:
        assert _stop(proc, signal.SIGTERM) == 0  # the `view` fixture stops with Ctrl-C
    viewer = json.loads((run / "map_summary.json").read_text())["viewer"]
    kfs = [r["keyframe"] for r in viewer["log"]]
    assert kfs[0] == 1 and kfs == sorted(kfs) and viewer["refreshes"] == len(kfs)
    assert (run / "loss.png").is_file() and (run / "scene_model.safetensors").is_file()
    assert Path(run / "loss.json").is_file()
