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


# -- the overlay: legend, timeline marks, follow and top cameras ------------------------------

CONTACT_T = 2.0


@pytest.fixture(scope="module")
def storied(browser, episode, tmp_path_factory):
    """An episode with a contact at 2.0 s and the goal reached at the end (tolerance 1.5 m)."""
    rec = episode(duration=6.0, n_peds=6)
    track = rec.robots["digit_0"]
    track.contacts = np.array([[CONTACT_T, 12, 0.0]])
    track.goal_tolerance = 1.5
    path = write_playback(rec, tmp_path_factory.mktemp("storied") / "playback.html")
    browser.get_log("browser")
    open_playback(browser, path)
    return browser, rec


def _diff_fraction(a: np.ndarray, b: np.ndarray) -> float:
    return float((np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > 30).mean())


def _shown_without(driver, path: list[str], t: float) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """Canvas at t with and without the scene node ``path``."""
    node = "viewer.scene_tree.find(arguments[0]).object"
    with_it = capture(driver, t)
    driver.execute_script(f"{node}.visible = false;", path)
    without = capture(driver, t)
    driver.execute_script(f"{node}.visible = true;", path)
    return with_it, without


def test_legend_lists_what_the_scene_holds(storied):
    from crowdsim.render.scene import build_scene
    from crowdsim.render.story import legend_entries

    driver, rec = storied
    keys = driver.execute_script(
        "return Array.from(document.querySelectorAll('#crowdsim-legend .entry'))"
        ".map(e => e.dataset.key);"
    )
    assert keys == [e["key"] for e in legend_entries(build_scene(rec))]
    assert {"goal", "path", "mpc", "contact"} <= set(keys)
    assert "fall" not in keys  # nothing fell: no entry for it
    title = driver.execute_script(
        "return Array.from(document.querySelectorAll('#crowdsim-title .field'))"
        ".map(e => e.dataset.field);"
    )
    assert title == ["scenario", "planner", "seed"]  # the synthetic record names no backend


def test_timeline_marks_jump_to_their_time(storied):
    from selenium.webdriver.common.by import By

    driver, rec = storied
    marks = driver.find_elements(By.CSS_SELECTOR, "#crowdsim-timeline .mark")
    assert [m.get_attribute("data-kind") for m in marks] == ["contact", "goal"]
    contact = marks[0]
    assert contact.is_displayed() and contact.size["width"] > 0
    seek(driver, 0.5)
    contact.click()
    assert driver.execute_script("return viewer.animator.time") == pytest.approx(CONTACT_T)
    # the page's cursor stands on the mark
    cursor = driver.find_element(By.ID, "crowdsim-cursor").location["x"]
    assert abs(cursor - contact.location["x"]) <= 3
    # pixels: the contact marker is drawn at its time and not before
    node = ["crowdsim", "robots", "digit_0", "contacts", "c0"]
    shown, hidden = _shown_without(driver, node, CONTACT_T)  # at the time the mark jumps to
    assert _diff_fraction(shown, hidden) > 0.001
    shown, hidden = _shown_without(driver, node, CONTACT_T - 0.5)
    assert _diff_fraction(shown, hidden) == 0.0
    # clicking the bar elsewhere seeks in proportion
    bar = driver.find_element(By.ID, "crowdsim-timeline")
    driver.execute_script(
        "var r = arguments[0].getBoundingClientRect();"
        "arguments[0].dispatchEvent(new MouseEvent('click', {clientX: r.left + 0.75 * r.width,"
        " clientY: r.top + 5, bubbles: true}));",
        bar,
    )
    duration = rec.times[-1] - rec.times[0]
    assert driver.execute_script("return viewer.animator.time") == pytest.approx(
        0.75 * duration, abs=0.05
    )


def _robot_centroid(driver, t: float) -> tuple[float, float]:  # noqa: ANN001
    shown, hidden = _shown_without(driver, ["crowdsim", "robots", "digit_0", "digit"], t)
    ys, xs = np.nonzero(np.abs(shown.astype(int) - hidden.astype(int)).sum(axis=2) > 30)
    assert xs.size > 200, "Digit is not in the picture"
    return xs.mean() / shown.shape[1], ys.mean() / shown.shape[0]


def test_follow_camera_keeps_digit_in_the_middle(storied):
    driver, rec = storied
    assert driver.execute_script("return window.crowdsimCamera") == "follow"
    com = rec.robots["digit_0"].com
    targets = []
    for t in (0.4, 5.6):
        cx, cy = _robot_centroid(driver, t)
        assert 0.35 < cx < 0.65 and 0.25 < cy < 0.75, (t, cx, cy)
        targets.append(driver.execute_script("return viewer.controls.target.toArray();"))
    # the camera moved with Digit (4.2 m along x between the two times)
    moved = targets[1][0] - targets[0][0]
    assert moved == pytest.approx(com[14, 0] - com[1, 0], abs=0.05)
    readout = driver.find_element("id", "crowdsim-readout").text
    assert "digit_0: speed 0.80 m/s" in readout


def test_top_view_button_looks_down_on_the_scene(storied):
    from selenium.webdriver.common.by import By

    driver, _ = storied
    follow_view = capture(driver, 3.0)
    driver.find_element(By.CSS_SELECTOR, "#crowdsim-camera button[data-mode='top']").click()
    try:
        assert driver.execute_script("return window.crowdsimCamera") == "top"
        cam = driver.execute_script("return viewer.camera.position.toArray();")
        target = driver.execute_script("return viewer.controls.target.toArray();")
        assert cam[1] > 5.0 and abs(cam[0] - target[0]) < 1e-6  # straight above
        top_view = capture(driver, 3.0)
        assert _diff_fraction(follow_view, top_view) > 0.05
        # the picture stays still while time moves: the camera does not follow here
        assert driver.execute_script("return viewer.controls.target.toArray();") == target
    finally:
        driver.find_element(By.CSS_SELECTOR, "#crowdsim-camera button[data-mode='follow']").click()
