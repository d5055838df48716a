"""The README's picture of the live view: a real mission, a real viewer, headless Chromium.

    python -m experiments.live_view_picture figures/live_view.png

Starts a broker (8 robots, 6 targets, loss 0.2, wall clock at 10x), its agents and
``launch.py view`` as processes on loopback, opens the page in headless Chromium (Debian's
chromium and chromium-driver, driven by Selenium), waits until tick 60 and saves a
screenshot. Every process it starts is stopped, by pid, on the way out.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from runtime.local import free_port

LAUNCH = Path(__file__).resolve().parents[1] / "launch.py"
ROBOTS = 8
MISSION = ["--robots", str(ROBOTS), "--targets", "6", "--seed", "11", "--loss", "0.2", "--duration", "400",
           "--clock", "wall", "--time-scale", "10"]
CHROMIUM_FLAGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--window-size=1000,800"]


def main(argv: list[str] | None = None) -> int:
    """Write the screenshot; returns the exit status."""
    p = argparse.ArgumentParser(prog="python -m experiments.live_view_picture", description=__doc__.splitlines()[0])
    p.add_argument("png", type=Path)
    p.add_argument("--tick", type=int, default=60, help="tick to wait for before the screenshot (default 60)")
    args = p.parse_args(argv)
    missing = [name for name in ("chromium", "chromedriver") if shutil.which(name) is None]
    if missing:  # before anything starts: one line, not a traceback from selenium
        sys.stderr.write(f"{p.prog}: error: headless Chromium is needed and {' and '.join(missing)} is not "
                         "on PATH: install Debian's chromium and chromium-driver (apt-get install chromium "
                         "chromium-driver)\n")
        return 1
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    out = Path(tempfile.mkdtemp(prefix="ldrt-view-picture-"))
    processes: list[subprocess.Popen] = []

    def start(*command: str, **kwargs) -> subprocess.Popen:
        processes.append(subprocess.Popen([sys.executable, str(LAUNCH), *command], **kwargs))
        return processes[-1]

    profile = tempfile.mkdtemp(prefix="ldrt-chromium-")
    try:
        start("broker", "--listen", endpoint, *MISSION, "--no-progress", "--no-snapshot", "--out", str(out / "run"),
              stderr=subprocess.DEVNULL)
        viewer = start("view", "--connect", endpoint, "--port", "0", stdout=subprocess.PIPE, text=True)
        url = viewer.stdout.readline().strip().rsplit(" ", 1)[-1]
        start("agent", "--connect", endpoint, "--ids", f"0-{ROBOTS - 1}", stderr=subprocess.DEVNULL)
        options = webdriver.ChromeOptions()
        options.binary_location = shutil.which("chromium")
        for flag in [*CHROMIUM_FLAGS, f"--user-data-dir={profile}"]:
            options.add_argument(flag)
        browser = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
        try:
            browser.get(url)

            def reached(b) -> bool:
                shown = b.find_element(By.ID, "tick").text.split("/")[0]
                return shown.isdigit() and int(shown) >= args.tick

            WebDriverWait(browser, 120, poll_frequency=0.05).until(reached)
            time.sleep(0.2)  # let the canvas finish the frame it is on
            args.png.parent.mkdir(parents=True, exist_ok=True)
            browser.save_screenshot(str(args.png))
        finally:
            browser.quit()
        print(f"live view screenshot in {args.png}")
        return 0
    finally:
        for process in processes:
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                process.kill()
        shutil.rmtree(profile, ignore_errors=True)
        shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
