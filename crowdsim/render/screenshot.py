"""Open a playback.html in headless Chromium (Debian's package) and capture pictures.

Used by the browser tests and to make the pictures in docs/::

    python -m crowdsim.render.screenshot RUN/playback.html --times 2 10 --out docs/img/playback

writes ``docs/img/playback_t2.0.png`` and ``docs/img/playback_t10.0.png`` (the page's own
follow camera; ``--camera top`` presses its top-view button first, ``--follow digit_0
--distance 5`` points a fixed camera at that robot, ``--marks`` also clicks each timeline mark
and saves ``..._contact_t9.0.png`` and so on). Needs selenium (the
``test`` extra) and ``/usr/bin/chromium`` with ``/usr/bin/chromedriver``. Nothing is fetched:
background networking, component updates, sync and QUIC are off and the profile is fresh.

Example (needs Chromium, hence skipped as a doctest):
    >>> with chromium() as driver:  # doctest: +SKIP
    ...     open_playback(driver, Path("playback.html"))
    ...     image = capture(driver, 1.0)
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import io
import shutil
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
CHROMIUM_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",  # WebGL on the CPU (SwiftShader), no GPU needed
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--disable-extensions",
)


def chromium_paths() -> tuple[str, str] | None:
    """(chromium, chromedriver) if both are installed, else None."""
    browser = CHROMIUM if Path(CHROMIUM).exists() else shutil.which("chromium")
    driver = CHROMEDRIVER if Path(CHROMEDRIVER).exists() else shutil.which("chromedriver")
    if browser and driver:
        return browser, driver
    return None


@contextlib.contextmanager
def chromium(width: int = 960, height: int = 640) -> Iterator[object]:
    """A headless Chromium WebDriver with a fresh profile, logging the console."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    paths = chromium_paths()
    if paths is None:
        raise RuntimeError(f"Chromium not found (install the Debian packages; {CHROMIUM})")
    with tempfile.TemporaryDirectory(prefix="crowdsim-chromium-") as profile:
        options = webdriver.ChromeOptions()
        options.binary_location = paths[0]
        for flag in CHROMIUM_FLAGS:
            options.add_argument(flag)
        options.add_argument(f"--user-data-dir={profile}")
        options.add_argument(f"--window-size={width},{height}")
        options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        driver = webdriver.Chrome(service=Service(paths[1]), options=options)
        try:
            yield driver
        finally:
            driver.quit()


def open_playback(driver, path: Path, timeout: float = 60.0) -> None:  # noqa: ANN001
    """Load a playback file (or any Meshcat page URL) and wait until its scene is built."""
    url = path if isinstance(path, str) else Path(path).resolve().as_uri()
    driver.get(url)
    deadline = time.monotonic() + timeout
    while not driver.execute_script("return window.crowdsimReady === true"):
        if time.monotonic() > deadline:
            raise TimeoutError(f"{url}: the viewer did not finish loading in {timeout} s")
        time.sleep(0.1)


def seek(driver, t: float) -> None:  # noqa: ANN001
    """Pause the animation and move it to time t (seconds)."""
    driver.execute_script(
        "viewer.animator.pause(); viewer.animator.seek(arguments[0]);"
        "viewer.animator.display_progress(arguments[0]);"
        # the page's overlay (readout, cursor, follow camera) catches up at once
        "if (window.crowdsimUpdate) { window.crowdsimUpdate(); }",
        float(t),
    )


def set_camera(driver, mode: str) -> None:  # noqa: ANN001
    """Press the page's camera button: ``follow`` (Digit, the default), ``top`` or ``free``."""
    found = driver.execute_script(
        "var b = document.querySelector('#crowdsim-camera button[data-mode=\"' + arguments[0]"
        " + '\"]'); if (!b) return false; b.click(); return true;",
        mode,
    )
    if not found:
        raise ValueError(f"camera {mode!r}: this page has follow, top and free")


_FOLLOW_JS = """
var digit = viewer.scene_tree.find(["crowdsim", "robots", arguments[0], "digit"]);
var body = Object.values(digit.children)[0];
if (body === undefined) return false;
body.object.updateWorldMatrix(true, false);
var e = body.object.matrixWorld.elements;
// Three.js world is y-up: Meshcat's (x, y, z) is Three's (x, z, -y)
viewer.controls.target.set(e[12], 0.5, e[14]);
viewer.camera.position.set(e[12] + arguments[1], arguments[2], e[14] + arguments[3]);
viewer.controls.update();
viewer.set_dirty();
return true;
"""


def follow(driver, robot: str, distance: float = 5.0, height: float = 3.0) -> bool:  # noqa: ANN001
    """Point the camera at robot ``robot`` (from the -y side at ``distance``, ``height``)."""
    return bool(driver.execute_script(_FOLLOW_JS, robot, 0.0, height, distance))


def capture(driver, t: float | None = None) -> np.ndarray:  # noqa: ANN001
    """The WebGL canvas as an (H, W, 4) uint8 array, after seeking to t if given."""
    from PIL import Image

    if t is not None:
        seek(driver, t)
    uri = driver.execute_script("return viewer.capture_image();")
    data = base64.b64decode(uri.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGBA"))


def screenshot(
    driver,  # noqa: ANN001
    path: Path,
    t: float | None = None,
    follow_robot: str | None = None,
    distance: float = 5.0,
    camera: str | None = None,
) -> Path:
    """Save the whole page (canvas, Meshcat's controls and the legend) as PNG."""
    if camera is not None:
        set_camera(driver, camera)
    if t is not None:
        seek(driver, t)
    if follow_robot is not None:
        driver.execute_script("viewer.render();")  # world matrices of the sought frame
        if not follow(driver, follow_robot, distance, 0.8 * distance):
            raise ValueError(f"no robot {follow_robot!r} in this playback")
    time.sleep(0.3)  # let the render loop draw the frame
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    driver.save_screenshot(str(path))
    return path


def click_marks(driver, out: str | Path) -> list[Path]:  # noqa: ANN001
    """Click each timeline mark in turn (as a reader would) and save the page after each:
    ``{out}_{kind}_t{time}.png``."""
    from selenium.webdriver.common.by import By

    saved = []
    for mark in driver.find_elements(By.CSS_SELECTOR, "#crowdsim-timeline .mark"):
        mark.click()
        driver.execute_script("if (window.crowdsimUpdate) { window.crowdsimUpdate(); }")
        time.sleep(0.3)
        kind, t = mark.get_attribute("data-kind"), float(mark.get_attribute("data-time"))
        path = Path(f"{out}_{kind}_t{t:.1f}.png")
        path.parent.mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(str(path))
        saved.append(path)
    return saved


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("playback", type=Path, help="a playback.html")
    parser.add_argument(
        "--times", type=float, nargs="+", default=[0.0], help="animation times to capture (s)"
    )
    parser.add_argument("--out", type=Path, required=True, help="output prefix (PNG per time)")
    parser.add_argument(
        "--size", type=int, nargs=2, default=(1200, 760), metavar=("W", "H"),
        help="window size in pixels (default 1200 760)",
    )  # fmt: skip
    parser.add_argument(
        "--camera", choices=["follow", "top", "free"], default=None,
        help="press the page's camera button first (default: the page's, follow)",
    )  # fmt: skip
    parser.add_argument(
        "--follow", default=None, metavar="ROBOT", help="point a fixed camera at this robot"
    )
    parser.add_argument("--distance", type=float, default=5.0, help="camera distance (--follow)")
    parser.add_argument(
        "--marks", action="store_true",
        help="also click each timeline mark (contact, fall, goal) and save the page after each",
    )  # fmt: skip
    args = parser.parse_args(argv)
    with chromium(*args.size) as driver:
        open_playback(driver, args.playback)
        for t in args.times:
            out = screenshot(
                driver, Path(f"{args.out}_t{t:.1f}.png"), t, args.follow, args.distance,
                args.camera,
            )  # fmt: skip
            print(out)
        if args.marks:
            for out in click_marks(driver, args.out):
                print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
