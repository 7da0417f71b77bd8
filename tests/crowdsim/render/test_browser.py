"""A generated playback.html in real headless Chromium (Debian's package): it draws, it moves
with the animation time, it logs no errors and it fetches nothing."""

from __future__ import annotations

import os

import numpy as np
import pytest

from crowdsim.render import write_playback
from crowdsim.render.screenshot import capture, chromium, chromium_paths, open_playback, seek

pytestmark = pytest.mark.browser

COUNT_PEDS_JS = """
var peds = viewer.scene_tree.find(["crowdsim", "peds"]);
var n = 0;
for (var name in peds.children) {
  var node = peds.children[name];
  if (!node.object.visible) continue;
  var shown = false;
  for (var kind in node.children) {
    if (node.children[kind].object.visible) shown = true;
  }
  if (shown) n += 1;
}
return n;
"""


@pytest.fixture(scope="module")
def browser():
    if chromium_paths() is None:
        if os.environ.get("CI"):
            pytest.fail("CI must have /usr/bin/chromium and chromedriver (.ci/run installs them)")
        pytest.skip("Chromium not installed (apt-get install chromium chromium-driver)")
    with chromium(800, 600) as driver:
        yield driver


@pytest.fixture(scope="module")
def loaded(browser, episode, tmp_path_factory):
    rec = episode(duration=6.0, n_peds=6)
    path = write_playback(rec, tmp_path_factory.mktemp("playback") / "playback.html")
    browser.get_log("browser")  # drop anything from before this page
    open_playback(browser, path)
    return browser, rec


def test_canvas_rendered_scene(loaded):
    driver, _ = loaded
    image = capture(driver, 1.0)
    assert image.shape[0] > 100 and image.shape[1] > 100
    colours = np.unique(image.reshape(-1, 4), axis=0)
    assert len(colours) > 100  # not a blank or flat canvas
    # the episode's objects are what is drawn: hiding them changes the picture
    driver.execute_script('viewer.scene_tree.find(["crowdsim"]).object.visible = false;')
    without = capture(driver, 1.0)
    driver.execute_script('viewer.scene_tree.find(["crowdsim"]).object.visible = true;')
    assert (np.abs(image.astype(int) - without.astype(int)).sum(axis=2) > 30).mean() > 0.005


def test_picture_changes_with_animation_time(loaded):
    driver, _ = loaded
    early, late = capture(driver, 0.5), capture(driver, 5.0)
    changed = (np.abs(early.astype(int) - late.astype(int)).sum(axis=2) > 30).mean()
    assert changed > 0.002
    again = capture(driver, 0.5)
    np.testing.assert_array_equal(early, again)  # seeking is reproducible


def test_pedestrian_count_per_frame_in_browser(loaded):
    driver, rec = loaded
    expected = np.isfinite(rec.ped_positions[..., 0]).sum(axis=1)
    for k in (0, 2, len(rec.times) // 2, len(rec.times) - 2):
        seek(driver, rec.times[k] + 1e-3)
        assert driver.execute_script(COUNT_PEDS_JS) == expected[k], k


def test_time_controls_present(loaded):
    driver, rec = loaded
    assert driver.execute_script("return viewer.animator.duration") == pytest.approx(
        rec.times[-1], abs=1e-3
    )
    labels = driver.execute_script(
        "return Array.from(document.querySelectorAll('.property-name')).map(e => e.textContent);"
    )
    assert {"play", "pause", "reset", "time"} <= set(labels)


def test_no_errors_and_nothing_fetched(loaded):
    driver, _ = loaded
    capture(driver, 2.0)
    logs = driver.get_log("browser")
    errors = [e for e in logs if e["level"] == "SEVERE"]
    assert not errors, errors
    resources = driver.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name);"
    )
    assert resources == []


def test_live_viewer_in_browser(browser, episode):
    import time

    from crowdsim.render.live import LiveViewer

    rec = episode(duration=2.0, n_peds=4)
    src = rec.robots["digit_0"]
    with LiveViewer(rec, realtime=False) as viewer:
        viewer.update(0, {"digit_0": (src.qpos_times[:1], src.qpos[:1])})
        viewer.flush()
        browser.get_log("browser")
        browser.get(viewer.url)
        for k in range(1, rec.n_frames):
            sel = (src.qpos_times > rec.times[k - 1]) & (src.qpos_times <= rec.times[k])
            viewer.update(k, {"digit_0": (src.qpos_times[sel], src.qpos[sel])})
        viewer.flush()
        expected = int(np.isfinite(rec.ped_positions[-1, :, 0]).sum())
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            if browser.execute_script("return typeof viewer !== 'undefined'") and (
                browser.execute_script(COUNT_PEDS_JS) == expected
            ):
                break
            time.sleep(0.2)
        assert browser.execute_script(COUNT_PEDS_JS) == expected
        image = capture(browser)
        assert len(np.unique(image.reshape(-1, 4), axis=0)) > 100
        pelvis = browser.execute_script(
            'return viewer.scene_tree.find(["crowdsim", "robots", "digit_0", "digit", "pelvis"])'
            ".object.position.toArray();"
        )
        np.testing.assert_allclose(pelvis[0], src.qpos[-1, 0], atol=0.05)
        # Meshcat's own server has no favicon; the browser asks for one on http:// pages
        logs = browser.get_log("browser")
        errors = [e for e in logs if e["level"] == "SEVERE" and "favicon.ico" not in e["message"]]
        assert not errors, errors
