"""The live view in a real browser (headless Chromium driven by Selenium) during real missions:
the tick advances, the robot count is right, a robot shows as failed once its agent is killed,
and the page says so when the mission ends or the broker dies."""

import os
import shutil
import signal
import tempfile

import pytest
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

from runtime.local import free_port
from tests import chromium

pytestmark = [pytest.mark.slow, pytest.mark.browser, pytest.mark.timeout(240)]

# Flags for a sandboxed, offline machine: no first-run, sync or background connections.
CHROMIUM_FLAGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--window-size=1100,760"]


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium (Debian's chromium and chromium-driver; the test session installs
    them when it can, tests/chromium.py, and otherwise these tests fail saying what to install)."""
    reason = chromium.missing_reason()
    if reason is not None:
        pytest.fail(reason, pytrace=False)
    binary, driver = shutil.which("chromium"), shutil.which("chromedriver")
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    profile = tempfile.mkdtemp(prefix="ldrt-chromium-")
    for flag in [*CHROMIUM_FLAGS, f"--user-data-dir={profile}"]:
        options.add_argument(flag)
    chrome = webdriver.Chrome(service=Service(driver), options=options)
    try:
        yield chrome
    finally:
        chrome.quit()
        shutil.rmtree(profile, ignore_errors=True)


def text(browser, element: str) -> str:
    return browser.find_element(By.ID, element).text


def wait_for(browser, predicate, timeout: float = 30.0, what: str = ""):
    WebDriverWait(browser, timeout, poll_frequency=0.1).until(
        lambda b: predicate(b), message=f"{what}; status {text(browser, 'status')!r}")


def open_view(missions, endpoint: str, browser) -> None:
    viewer = missions.viewer(endpoint)
    url = viewer.wait_line("live view of run", 30).rsplit(" ", 1)[-1]
    browser.get(url)


def test_the_page_follows_a_mission_and_shows_a_failed_robot_and_a_dead_broker(missions, browser, tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    broker = missions.broker(endpoint, ["--robots", "6", "--targets", "6", "--duration", "4000", "--seed", "3",
                                        "--clock", "wall", "--time-scale", "20"], tmp_path / "run")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    missions.agent(endpoint, "0-2")
    doomed = missions.agent(endpoint, "3-5")
    open_view(missions, endpoint, browser)
    wait_for(browser, lambda b: text(b, "tick") not in ("-", ""), what="no tick shown")
    first = int(text(browser, "tick").split("/")[0])
    wait_for(browser, lambda b: int(text(b, "tick").split("/")[0]) > first + 5, what="the tick does not advance")
    assert text(browser, "robots") == "6" and text(browser, "failed") == "none"
    assert text(browser, "status") == "running"

    os.kill(doomed.pid, signal.SIGKILL)
    wait_for(browser, lambda b: text(b, "failed") == "R3, R4, R5", what="the killed agent's robots not failed")

    os.kill(broker.pid, signal.SIGKILL)
    wait_for(browser, lambda b: "the broker is gone" in text(b, "status"), what="the dead broker not reported")


def test_the_page_says_when_the_mission_ended(missions, browser, tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    broker = missions.broker(endpoint, ["--robots", "4", "--targets", "3", "--duration", "300", "--seed", "9",
                                        "--clock", "wall", "--time-scale", "100"], tmp_path / "run")
    broker.wait_event(lambda e: e.get("event") == "listening", 30)
    open_view(missions, endpoint, browser)  # before the agents: the page waits for the start
    missions.agent(endpoint, "0-3")
    wait_for(browser, lambda b: text(b, "status") == "mission ended: done", timeout=60, what="no end shown")
    assert text(browser, "tick") == "299/300" and broker.wait(30) == 0
