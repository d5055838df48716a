"""The test session provides the browser test's Chromium, or says in one line what to install."""

import os
import shutil

from tests import chromium


def test_nothing_is_done_when_chromium_is_there(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: f"/usr/bin/{name}")
    monkeypatch.setattr(chromium, "_apt", lambda args: (_ for _ in ()).throw(AssertionError("apt-get ran")))
    said = []
    assert chromium.provide(said.append) is None and said == []


def test_a_user_who_cannot_install_is_told_what_to_install_in_one_line(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    said = []
    reason = chromium.provide(said.append)
    assert said == [] and "\n" not in reason
    assert "chromium and chromedriver" in reason and chromium.INSTALL_HINT in reason


def test_root_installs_once_announced_and_a_failed_install_is_one_line(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: "/usr/bin/apt-get" if name == "apt-get" else None)
    monkeypatch.setattr(os, "geteuid", lambda: 0)
    calls = []

    class Done:
        returncode, stdout = 100, ""
        stderr = "E: Unable to locate package chromium-driver\n"

    monkeypatch.setattr(chromium, "_apt", lambda args: calls.append(args) or Done())
    said = []
    reason = chromium.provide(said.append)
    assert len(said) == 1 and "installing chromium and chromium-driver" in said[0]
    assert calls == [["update", "-qq"]]  # stopped at the failed step
    assert "\n" not in reason and "Unable to locate package" in reason and chromium.INSTALL_HINT in reason
