"""The dashboard in a real browser: headless Chromium (Debian's chromium and chromium-driver)
driven by Selenium, against `empirobot learn --dashboard` running in its own process.

Set EMPIROBOT_SCREENSHOTS=DIR to keep the screenshots the tests take (docs/images has the
README's)."""

from __future__ import annotations

import os
import queue
import shutil
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")
webdriver = pytest.importorskip("selenium.webdriver")

from dashboard_helpers import integrity, trained_folder  # noqa: E402

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None or DRIVER is None,
    reason="needs Debian's chromium and chromium-driver (apt-get install chromium "
    "chromium-driver; .ci/run installs them)",
)


def _browser():
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1400,1250",
        "--hide-scrollbars",
    ):
        opts.add_argument(arg)
    return webdriver.Chrome(service=Service(DRIVER), options=opts)


def _shot(driver, name: str, tmp_path: Path, full: bool = False) -> Path:
    path = tmp_path / name
    if full:  # the whole page, not only the window
        height = driver.execute_script("return document.documentElement.scrollHeight")
        driver.set_window_size(1400, min(int(height) + 140, 4000))
        time.sleep(0.3)
    driver.save_screenshot(str(path))
    keep = os.environ.get("EMPIROBOT_SCREENSHOTS")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(keep) / name)
    return path


class Learn:
    """`empirobot learn --dashboard` in its own process; its stdout lines in a queue."""

    def __init__(self, data: Path, episodes: int) -> None:
        exe = Path(sys.executable).parent / "empirobot"
        cmd = [str(exe), "learn", "--episodes", str(episodes), "--data", data.name]
        env = dict(os.environ, MPLBACKEND="Agg", COLUMNS="200")
        self.proc = subprocess.Popen(
            [*cmd, "--dashboard"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env=env,
            cwd=data.parent,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.out: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.out.append(line)
            self.lines.put(line)

    def url(self, timeout: float = 60.0) -> str:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                assert self.proc.poll() is None, f"learn ended: {''.join(self.out)}"
                continue
            if line.startswith("dashboard: "):
                return line.split(" ", 1)[1].strip()
        raise AssertionError("learn printed no dashboard address")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)


def _wait(predicate, timeout: float, what: str):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def _open_richest_row(driver) -> None:
    """Click the episode row with the most kept frames (a servo correction, if any)."""
    driver.execute_script(
        """const rows = [...document.querySelectorAll('#log tbody tr')];
        const n = (tr) => parseInt(tr.cells[6].textContent) || 0;
        rows.sort((a, b) => n(b) - n(a))[0].click();"""
    )
    _wait(
        lambda: driver.execute_script(
            "return [...document.querySelectorAll('#frames-list img')].length > 0 &&"
            " [...document.querySelectorAll('#frames-list img')].every(i => i.complete)"
        ),
        10,
        "the episode's frames",
    )


def _rows(driver) -> list[list]:
    return driver.execute_script(
        "return window.dashboard ? dashboard.episodes.map(r => [r.id, r._arrived, r._live]) : []"
    )


def _state(driver) -> str:
    return driver.find_element("id", "state").text


def _episode_times(db: Path) -> dict[int, float]:
    con = sqlite3.connect(f"{db.resolve().as_uri()}?mode=ro", uri=True)
    try:
        return {i: t for i, t in con.execute("SELECT id, t FROM episodes")}
    finally:
        con.close()


@pytest.fixture
def folder(tmp_path_factory, tmp_path: Path) -> Path:
    return trained_folder(tmp_path_factory, tmp_path / "empirobot-data")


def test_two_pages_follow_a_running_learn(folder: Path, tmp_path: Path) -> None:
    """Both pages load and show each episode within 2 s of its end; closing one changes
    nothing for the run or the other page."""
    learn = Learn(folder, 150)
    first = second = None
    try:
        url = learn.url()
        first, second = _browser(), _browser()
        first.get(url)
        second.get(url)
        assert first.title.startswith("empirobot")
        _wait(lambda: len(_rows(second)) >= 10, 30, "episodes on the second page")
        second.quit()
        second = None
        _wait(lambda: len(_rows(first)) >= 60, 30, "60 episodes on the first page")
        _open_richest_row(first)
        _shot(first, "dashboard.png", tmp_path, full=True)
        frames = first.find_element("id", "frames")
        frames.screenshot(str(tmp_path / "dashboard-episode.png"))
        if os.environ.get("EMPIROBOT_SCREENSHOTS"):
            shutil.copy(tmp_path / "dashboard-episode.png", os.environ["EMPIROBOT_SCREENSHOTS"])
        assert learn.proc.wait(timeout=60) == 0
        _wait(lambda: _state(first) == "finished", 10, "the page to say finished")
        rows = _rows(first)
    finally:
        for b in (first, second):
            if b is not None:
                b.quit()
        learn.close()
    ok, n, ids = integrity(folder / "experience.sqlite3")
    assert ok == "ok" and n == 152
    assert [r[0] for r in rows] == ids[-len(rows) :] and rows[-1][0] == n
    times = _episode_times(folder / "experience.sqlite3")
    live = [(i, arrived / 1000.0 - times[i]) for i, arrived, pushed in rows if pushed]
    assert len(live) >= 50, "the page got most episodes pushed while they ran"
    late = [(i, round(d, 2)) for i, d in live if d > 2.0]
    assert not late, f"episodes shown later than 2 s after they ended: {late[:5]}"
    assert "150 episodes, " in "".join(learn.out)


def test_stop_in_the_page_ends_learn_with_the_store_intact(folder: Path, tmp_path: Path) -> None:
    learn = Learn(folder, 100000)
    page = None
    try:
        url = learn.url()
        page = _browser()
        page.get(url)
        _wait(lambda: len(_rows(page)) >= 20, 30, "20 episodes on the page")
        page.find_element("id", "pause").click()
        _wait(lambda: _state(page) == "paused", 5, "the page to say paused")
        held = len(_rows(page))
        time.sleep(1.0)
        assert len(_rows(page)) <= held + 1, "PAUSE did not hold the loop"
        page.find_element("id", "resume").click()
        _wait(lambda: len(_rows(page)) >= held + 10, 20, "the loop to go on after RESUME")
        page.find_element("id", "stop").click()
        assert learn.proc.wait(timeout=20) == 0
        _wait(lambda: _state(page) == "stopped", 10, "the page to say stopped")
        _shot(page, "dashboard-stopped.png", tmp_path)
        shown = _rows(page)
    finally:
        if page is not None:
            page.quit()
        learn.close()
    out = "".join(learn.out)
    ok, n, ids = integrity(folder / "experience.sqlite3")
    assert ok == "ok" and ids == list(range(1, n + 1))
    assert f"the store holds {n} episode(s)" in out, out
    assert "stopped: STOP pressed on the dashboard" in out
    assert shown[-1][0] == n  # the page shows every recorded episode, the last included
    assert n < 100000


def test_a_bad_token_is_refused(folder: Path) -> None:
    from empirobot.dashboard import attach
    from empirobot.learning.folder import SimFolder

    f = SimFolder.open(folder, 0, "hobby")
    robot, store = f.robot, f.store
    page = _browser()
    try:
        with store, attach(robot, token="right-token", say=None) as dash:
            base = dash.url.split("?")[0]
            page.get(base + "?token=wrong")
            assert "wrong token" in page.find_element("tag name", "body").text
            page.get(base)
            assert "wrong token" in page.find_element("tag name", "body").text
            page.get(dash.url)
            _wait(lambda: _state(page) == "running", 10, "the page with the right token")
    finally:
        page.quit()
