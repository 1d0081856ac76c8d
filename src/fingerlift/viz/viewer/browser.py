"""Open viewer pages in a headless Chromium, offline (for the browser tests, the benchmark and
screenshots).

Chromium (Debian's ``chromium`` and ``chromium-driver`` packages) is driven by Selenium, given
the driver's path so that Selenium never downloads one. The browser starts with a new empty
profile and with every background connection (updates, sync, field trials, QUIC) switched off,
so that it makes no network request of its own. ``python -m fingerlift.viz.viewer.browser
PAGE.html SHOT.png`` writes a screenshot of a page.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-default-apps", "--disable-extensions", "--metrics-recording-only", "--mute-audio")


def missing() -> str | None:
    """Why no browser can be started here (None when one can)."""
    for path in (CHROMIUM, CHROMEDRIVER):
        if not Path(path).exists():
            return f"{path} is not installed (apt-get install chromium chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    return None


class Browser:
    """One headless Chromium session (use as a context manager).

    Parameters
    ----------
    width, height : int
        The window size (CSS pixels).
    """

    def __init__(self, width: int = 1400, height: int = 2200):
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        self.profile = tempfile.mkdtemp(prefix="fingerlift-chromium-")
        opts = webdriver.ChromeOptions()
        opts.binary_location = CHROMIUM
        for flag in (*FLAGS, f"--user-data-dir={self.profile}", f"--window-size={width},{height}"):
            opts.add_argument(flag)
        opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
        self.driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)

    def __enter__(self) -> "Browser":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.driver.quit()
        shutil.rmtree(self.profile, ignore_errors=True)

    def open(self, page: Path, timeout: float = 30.0) -> float:
        """Load ``page`` (a file) and wait until Bokeh has drawn it; returns the seconds it took."""
        self.console()  # drop the logs of earlier pages
        self.requests()
        t0 = time.perf_counter()
        self.driver.get(Path(page).absolute().as_uri())
        while time.perf_counter() - t0 < timeout:
            if self.driver.execute_script(
                    "return typeof Bokeh !== 'undefined' && Bokeh.documents.length > 0 && "
                    "Bokeh.index.roots.length > 0 && Bokeh.index.roots.every(v => v.is_idle)"):
                return time.perf_counter() - t0
            time.sleep(0.02)
        raise TimeoutError(f"{page} was not drawn within {timeout} s")

    def busy(self) -> float:
        """Seconds the page's main thread has spent running tasks so far (Chrome's TaskDuration
        metric: CPU work, far steadier than wall time on a shared machine)."""
        self.driver.execute_cdp_cmd("Performance.enable", {})
        metrics = self.driver.execute_cdp_cmd("Performance.getMetrics", {})["metrics"]
        return float(next(m["value"] for m in metrics if m["name"] == "TaskDuration"))

    def console(self) -> list[dict]:
        """The browser console's entries since the last call."""
        return self.driver.get_log("browser")

    def requests(self) -> list[str]:
        """The URLs the page requested since the last call."""
        import json

        urls = []
        for entry in self.driver.get_log("performance"):
            msg = json.loads(entry["message"])["message"]
            if msg.get("method") == "Network.requestWillBeSent":
                urls.append(msg["params"]["request"]["url"])
        return urls

    def js(self, code: str, *args):
        """Run ``code`` (a function body) in the page; returns its value."""
        return self.driver.execute_script(code, *args)

    def click(self, x: float, y: float) -> None:
        """A real left click (mouse pressed and released) at viewport position (x, y) in CSS pixels."""
        for kind in ("mousePressed", "mouseReleased"):
            self.driver.execute_cdp_cmd("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y,
                                                                     "button": "left", "clickCount": 1})

    def screenshot(self, path: Path | None = None) -> bytes:
        """A PNG of the whole page (written to ``path`` when given)."""
        height = self.js("return document.documentElement.scrollHeight")
        width = self.js("return document.documentElement.scrollWidth")
        self.driver.set_window_size(max(width, 1400), height + 120)
        png = self.driver.get_screenshot_as_png()
        if path is not None:
            Path(path).write_bytes(png)
        return png


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m fingerlift.viz.viewer.browser PAGE.html SHOT.png", file=sys.stderr)
        return 2
    reason = missing()
    if reason:
        print(reason, file=sys.stderr)
        return 2
    with Browser() as b:
        seconds = b.open(Path(argv[0]))
        b.screenshot(Path(argv[1]))
        errors = [e["message"] for e in b.console() if e["level"] == "SEVERE"]
    print(f"opened in {seconds:.2f} s; {len(errors)} console errors; wrote {argv[1]}")
    for e in errors:
        print(e)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
