"""The tuning page behind its token, in two real headless Chromium browsers at once.

One server started with ``--token`` (on loopback, so that no other machine is served by a test; a
token given is required there as beyond loopback). Each browser has a profile of its own (its own
cookies): without the token a browser gets the one-line refusal, with the URL the server prints it
gets the page, whose own requests then carry the token's cookie; the two tune different values at
once and neither sees the other's.
"""
from __future__ import annotations

import socket
import subprocess
import sys

import pytest

pytest.importorskip("dash", reason="the tuning page needs the [app] extra (dash)")
pytest.importorskip("selenium.webdriver", reason="browser tests need selenium")

from test_app_browser import CHROMEDRIVER, CHROMIUM, FLAGS, element, open_page, set_parameter, text_of, \
    wait_for  # noqa: E402  (the module skips without Chromium or its driver)

from selenium import webdriver  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402

pytestmark = pytest.mark.fmu

TOKEN = "browser-test-token-0123456789"


@pytest.fixture(scope="module")
def served(native_ssp):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    process = subprocess.Popen([sys.executable, "-m", "ehsfmu.cli", "app", str(native_ssp), "--port", str(port),
                                "--token", TOKEN], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    line = process.stdout.readline()
    yield port, line
    process.terminate()
    process.wait(timeout=20)


def _browser(profile):
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={profile}")
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    driver.set_page_load_timeout(60)
    return driver


@pytest.fixture(scope="module")
def browsers(tmp_path_factory):
    drivers = [_browser(tmp_path_factory.mktemp(f"profile-{i}")) for i in range(2)]
    yield drivers
    for driver in drivers:
        driver.quit()


def test_two_browsers_behind_the_token_tune_at_once_apart(served, browsers):
    port, line = served
    url = f"http://127.0.0.1:{port}/?token={TOKEN}"
    assert url in line, line
    first, second = browsers
    first.get(f"http://127.0.0.1:{port}/")
    assert "this page needs its token" in first.find_element(By.TAG_NAME, "body").text
    assert not first.find_elements(By.ID, "graph")
    for driver in browsers:
        open_page(driver, url)  # the page, then its callbacks with the cookie the token set
        assert element(driver, "real", "controller.eps").get_attribute("value") == "0.01"
    assert first.get_cookie(f"ehsfmu-app-token-{port}")["httpOnly"] is True
    # both change a value before either answer is in
    set_parameter(first, "controller.eps", "0.02")
    set_parameter(second, "controller.a", "12")
    wait_for(lambda: "changed: controller.eps = 0.02" in text_of(first, "status"), what="the first browser's run")
    wait_for(lambda: "changed: controller.a = 12" in text_of(second, "status"), what="the second browser's run")
    assert "controller.a" not in text_of(first, "status")
    assert "controller.eps" not in text_of(second, "status")
    assert element(first, "real", "controller.a").get_attribute("value") == "10.0"
    assert element(second, "real", "controller.eps").get_attribute("value") == "0.01"
    set_parameter(second, "plant.ks", "130000")
    wait_for(lambda: "plant.ks = 130000" in text_of(second, "status"), what="the second browser's next run")
    status = text_of(second, "status")
    assert "controller.a = 12" in status and "controller.eps" not in status
    assert "plant.ks" not in text_of(first, "status")
