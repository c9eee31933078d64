"""The report page in a real browser: headless Chromium (Debian's chromium + chromium-driver, driven by Selenium)
opens results/leaderboard.html from disk, offline, and every table and every embedded picture must render."""
import io
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from harness.experiment import build_experiment
from harness.reports.page import write_leaderboard
from harness.reports.rows import load_board
from harness.training.pool import run_many

pytestmark = pytest.mark.slow  # starts a server or a browser


def _browser(profile: Path):
    """Headless Chromium with its profile in `profile` (a tmp_path: without one it leaves
    /tmp/org.chromium.Chromium.* behind on every run)."""
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    binary = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    if not (binary and driver):
        message = "headless Chromium needs Debian's chromium and chromium-driver packages"
        if os.environ.get("CI"):
            pytest.fail(f"{message} in CI (.ci/run installs them)")
        pytest.skip(message)
    opts = webdriver.ChromeOptions()
    opts.binary_location = binary
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1400,1000",
                "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-quic"):
        opts.add_argument(arg)
    opts.add_argument(f"--user-data-dir={profile}")
    return webdriver.Chrome(service=Service(driver), options=opts)


def _pixels(png: bytes) -> np.ndarray:
    import imageio.v3 as iio

    return iio.imread(io.BytesIO(png))[..., :3].astype(float)


def _drawn(pixels: np.ndarray) -> float:
    """Fraction of pixels that are not (near) white: a blank or broken render is close to 0."""
    return float((pixels.min(axis=-1) < 235).mean())


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    results = tmp_path_factory.mktemp("page")
    # the shipped configurations as they are (all fast): the across-env sections pool shipped configurations only
    jobs = [(build_experiment(n), s) for n in ("sixstate_qlearning", "sixstate_value_iteration",
                                               "bandit_epsilon_greedy", "bandit_random") for s in range(2)]
    assert all(o.ok for o in run_many(jobs, results, workers=1))
    return write_leaderboard(load_board(results, warn=pytest.fail), results)["html"]


def test_report_page_renders_every_table_and_picture_in_headless_chromium(page, tmp_path):
    html = page.read_text()
    embedded = html.count("src='data:image/png;base64,")
    assert embedded >= 6 and "http" not in html.replace("https://", "").split("<body>")[0]  # nothing fetched
    browser = _browser(tmp_path / "chromium")
    try:
        browser.get(page.as_uri())
        assert browser.title == "Leaderboard"
        headings = [h.text for h in browser.find_elements("css selector", "h2")]
        assert "course/Bandit-v0" in headings and "course/GridWorld-v0 (layout=six_state)" in headings
        tables = browser.find_elements("css selector", "table")
        assert len(tables) == len(headings)  # one table per env section and per aggregate section
        for table in tables:
            rows = table.find_elements("css selector", "tbody tr")
            assert rows and all(r.text.strip() for r in rows)
            assert table.size["width"] > 100 and table.size["height"] > 20
        # sorting: a click on the IQM header orders that table's rows by it, a second click reverses them
        board = next(t for t in tables if len(t.find_elements("css selector", "tbody tr")) >= 2
                     and any(th.text.startswith("IQM") for th in t.find_elements("css selector", "th")))
        col = next(i for i, th in enumerate(board.find_elements("css selector", "th")) if th.text.startswith("IQM"))
        header = board.find_elements("css selector", "th")[col]

        def iqms():
            return [float(r.find_elements("css selector", "td")[col].text.split()[0].rstrip("*"))
                    for r in board.find_elements("css selector", "tbody tr")]
        header.click()
        assert iqms() == sorted(iqms())
        header.click()
        assert iqms() == sorted(iqms(), reverse=True)
        for link in browser.find_elements("css selector", "a[href^='#']"):  # the env index points at sections
            assert browser.find_elements("id", link.get_attribute("href").split("#")[1])
        images = browser.find_elements("css selector", "img")
        assert len(images) == embedded
        for img in images:
            ok = browser.execute_script("return arguments[0].complete && arguments[0].naturalWidth > 0", img)
            assert ok, f"picture did not load: {img.get_attribute('alt')}"
            browser.execute_script("arguments[0].scrollIntoView()", img)
            drawn = _drawn(_pixels(img.screenshot_as_png))
            assert 0.02 < drawn < 0.98, f"picture {img.get_attribute('alt')!r} renders blank ({drawn:.3f} drawn)"
        browser.execute_script("window.scrollTo(0, 0)")
        top = _pixels(browser.get_screenshot_as_png())
        assert _drawn(top) > 0.01 and top.std() > 10  # text and table borders, not an empty page
    finally:
        browser.quit()
