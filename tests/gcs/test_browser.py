"""The ground station in a real browser during a real demo: Debian's headless chromium, driven
by Playwright (its own browser downloads are never used: ``make install`` installs chromium).

The page must draw every vehicle, show coverage rising, recall one vehicle through the
confirmation and show it returning with the acknowledgement, and end on the coverage that the
demo's summary.json reports. ``UAVFLEET_GCS_SCREENSHOT=PATH`` also keeps the screenshot there
(docs/gcs.png comes from this test).
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from uavfleet.core.ports import free_port

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = Path("/usr/bin/chromium")
LAUNCH_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
]  # fmt: skip
pytestmark = [
    pytest.mark.slow,
    pytest.mark.e2e,
    pytest.mark.zenoh,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium (make install)"),
]


def _demo(out: Path, port: int) -> tuple[subprocess.Popen[str], queue.Queue[str], threading.Thread]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavfleet", "demo", "--uavs", "3", "--out", str(out),
         "--gcs", f"127.0.0.1:{port}", "--timeout-s", "240", "--time-scale", "6"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    lines: queue.Queue[str] = queue.Queue()

    def pump() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.put(line)

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    return proc, lines, reader


def _url(proc: subprocess.Popen[str], lines: queue.Queue[str]) -> str:
    seen = []
    while True:
        try:
            line = lines.get(timeout=90)
        except queue.Empty:
            raise AssertionError(f"the demo printed no station URL: {seen[-5:]}") from None
        seen.append(line)
        if line.startswith("demo: ground station at "):
            return line.split(" at ", 1)[1].strip()


def _coverage(page) -> float:
    return float(page.get_attribute("#coverage", "data-coverage") or 0)


def test_the_page_shows_a_live_demo_and_recalls_a_vehicle(tmp_path):
    from playwright.sync_api import expect, sync_playwright

    out = tmp_path / "demo"
    port = free_port()
    proc, lines, reader = _demo(out, port)
    try:
        url = _url(proc, lines)
        assert url.startswith(f"http://127.0.0.1:{port}/#token=")
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=LAUNCH_ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 820})
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            dialogs: list[str] = []

            def confirm(dialog) -> None:
                dialogs.append(dialog.message)
                dialog.accept()

            page.on("dialog", confirm)
            page.goto(url)
            # Locators and expect() only: the page's CSP forbids the eval that string
            # predicates need (and that is as it should be).
            vehicles = page.locator("#vehicles g.vehicle")
            expect(vehicles).to_have_count(3, timeout=90_000)
            ids = sorted(vehicles.nth(i).get_attribute("data-id") for i in range(3))
            assert ids == ["0", "1", "2"]
            expect(page.locator("#scale-bar")).to_have_count(1)
            expect(page.locator("#north-arrow")).to_have_count(1)
            # Coverage rises; the recall comes once a third of the field is covered.
            first = _coverage(page)
            for _ in range(900):
                if _coverage(page) > max(first, 0.33):
                    break
                page.wait_for_timeout(100)
            assert _coverage(page) > max(first, 0.33), "coverage did not rise"
            row = page.locator("#fleet tr[data-vehicle='1']")
            expect(row.locator("td.phase")).to_have_text("exploring")
            row.locator("button.recall").click()
            expect(row.locator("td.phase")).to_have_text("returning", timeout=30_000)
            expect(page.locator("#ack")).to_contain_text("acknowledged by 1", timeout=30_000)
            assert dialogs == ["Recall vehicle 1 to base?"]
            shot = tmp_path / "gcs.png"
            page.screenshot(path=str(shot))
            assert shot.stat().st_size > 10_000
            if os.environ.get("UAVFLEET_GCS_SCREENSHOT"):
                shutil.copy(shot, os.environ["UAVFLEET_GCS_SCREENSHOT"])
            proc.wait(timeout=240)
            summary = json.loads((out / "summary.json").read_text())
            assert _coverage(page) == summary["coverage"]
            assert not errors, errors
            browser.close()
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=30)
        reader.join(timeout=10)
        assert proc.stderr is not None
        proc.stderr.close()
