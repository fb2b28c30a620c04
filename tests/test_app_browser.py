"""The tuning page in a real headless Chromium (the distribution's chromium and chromedriver, Selenium).

One server (``ehsfmu app`` as a user starts it) and one browser for the module; the tests
run in order on the same page. Short stop times where the assertion allows.
"""
from __future__ import annotations

import json
import math
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("dash", reason="the tuning page needs the [app] extra (dash)")
webdriver = pytest.importorskip("selenium.webdriver", reason="browser tests need selenium")
CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
if not CHROMIUM.is_file():
    pytest.skip("browser tests need /usr/bin/chromium (Debian package chromium)", allow_module_level=True)
if not CHROMEDRIVER.is_file():
    pytest.skip("browser tests need /usr/bin/chromedriver (Debian package chromium-driver)",
                allow_module_level=True)

from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STOP = "3"
MAX_ERROR = re.compile(r"max \|e\| after 2 s = (\S+) N")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1500,1100")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(native_ssp):
    port = _free_port()
    process = subprocess.Popen([sys.executable, "-m", "ehsfmu.cli", "app", str(native_ssp), "--port", str(port)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    line = process.stdout.readline()
    url = f"http://127.0.0.1:{port}/"
    assert url in line, line
    yield url
    process.terminate()
    process.wait(timeout=20)


@pytest.fixture(scope="module")
def downloads(tmp_path_factory):
    return tmp_path_factory.mktemp("downloads")


@pytest.fixture(scope="module")
def browser(server, downloads, tmp_path_factory):
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    options.add_experimental_option("prefs", {"download.default_directory": str(downloads),
                                              "download.prompt_for_download": False})
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


def wait_for(condition, timeout=60.0, what="the page"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            value = condition()
        except Exception:  # the element is being re-rendered
            value = None
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def element(driver, kind, key):
    found = driver.execute_script("return document.getElementById(arguments[0])",
                                  json.dumps({"key": key, "type": kind}, separators=(",", ":")))
    assert found is not None, f"no {kind} control for {key}"
    return found


def text_of(driver, id_):
    return driver.find_element(By.ID, id_).text


def type_into(field, value):
    field.send_keys(Keys.CONTROL, "a")
    field.send_keys(Keys.BACKSPACE)
    field.send_keys(value, Keys.ENTER)


def choose(driver, key, value):
    """Pick ``value`` in the dropdown of parameter ``key``."""
    driver.execute_script("document.querySelectorAll('details').forEach(d => d.open = true)")
    element(driver, "other", key).click()
    option = wait_for(lambda: next(o for o in driver.find_elements(By.CSS_SELECTOR, "label.dash-dropdown-option")
                                   if o.find_element(By.TAG_NAME, "input").get_attribute("value") == value),
                      what=f"the option {value} of {key}")
    option.click()


def slider_position(driver, key) -> float:
    return float(element(driver, "slider", key).find_element(By.CSS_SELECTOR, "[role=slider]")
                 .get_attribute("aria-valuenow"))


def screenshot(driver, root, tmp_path):
    """The page as the docs show it; the docs' copy is refreshed only on request (a test run leaves the
    checkout as it was)."""
    driver.set_window_size(1500, 2150)  # tall enough for Tune and the band under the plot
    driver.execute_script("window.scrollTo(0, 0)")
    time.sleep(1.0)
    refresh = os.environ.get("EHSFMU_REFRESH_SCREENSHOT") == "1"
    shot = root / "docs" / "tuning-page.png" if refresh else tmp_path / "page.png"
    assert driver.save_screenshot(str(shot)) and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    driver.set_window_size(1500, 1100)


def set_parameter(driver, key, value, kind="real"):
    driver.execute_script("document.querySelectorAll('details').forEach(d => d.open = true)")
    type_into(element(driver, kind, key), value)


def trace(driver, name):
    return driver.execute_script(
        "const g = document.querySelector('#graph .js-plotly-plot');"
        "const t = g && g.data ? g.data.find(t => t.name === arguments[0]) : null;"
        "if (!t) return null;"
        "const full = (g._fullData || []).find(f => f.name === arguments[0]);"
        "const y = full && full.y && full.y.length !== undefined ? full.y : t.y;"
        "return y.bdata !== undefined ? y.bdata : Array.from(y);", name)


def trace_names(driver):
    return driver.execute_script("const g = document.querySelector('#graph .js-plotly-plot');"
                                 "return g && g.data ? g.data.map(t => t.name) : [];")


def cli_max_error(*arguments) -> str:
    out = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", *arguments, "--stop", STOP],
                         capture_output=True, text=True, check=True).stdout
    return MAX_ERROR.search(out).group(1)


def page_max_error(driver) -> str:
    return MAX_ERROR.search(text_of(driver, "metrics")).group(1)


def open_page(driver, url):
    driver.get(url)
    wait_for(lambda: MAX_ERROR.search(text_of(driver, "metrics")), what="the first run")
    before = text_of(driver, "status")
    type_into(driver.find_element(By.ID, "stop"), STOP)
    wait_for(lambda: f"{round(float(STOP) / 1e-4)} steps" in text_of(driver, "status") != before,
             what="the run with the short stop time")


def changed(driver, before: str, what: str):
    wait_for(lambda: text_of(driver, "metrics") != before and text_of(driver, "metrics"), what=what)


def test_page_loads_and_eps_redraws_with_the_cli_numbers(browser, server, native_ssp):
    open_page(browser, server)
    severe = [entry for entry in browser.get_log("browser") if entry["level"] == "SEVERE"]
    assert severe == []
    assert page_max_error(browser) == cli_max_error(str(native_ssp))
    error_before = trace(browser, "e")
    metrics_before = text_of(browser, "metrics")
    set_parameter(browser, "controller.eps", "0.005")
    changed(browser, metrics_before, "the run with eps = 0.005")
    assert trace(browser, "e") != error_before
    assert page_max_error(browser) == cli_max_error(str(native_ssp), "--set", "controller.eps=0.005")
    assert "controller.eps = 0.005" in text_of(browser, "status")
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


def test_an_out_of_range_value_is_refused_and_the_plot_stays(browser):
    error_before, metrics_before = trace(browser, "e"), text_of(browser, "metrics")
    set_parameter(browser, "controller.eps", "-1")
    refusal = wait_for(lambda: element(browser, "refusal", "controller.eps").text, what="the refusal")
    assert "allowed > 0, finite" in refusal and "controller.eps" in refusal
    assert "refused" in text_of(browser, "status")
    assert trace(browser, "e") == error_before and text_of(browser, "metrics") == metrics_before
    set_parameter(browser, "controller.eps", "0.005")
    wait_for(lambda: not element(browser, "refusal", "controller.eps").text, what="the refusal to go")


def test_pins_and_the_band(browser):
    browser.find_element(By.ID, "pin").click()
    wait_for(lambda: "1 pinned" in text_of(browser, "pin-count"), what="the pin")
    metrics_before = text_of(browser, "metrics")
    set_parameter(browser, "controller.Gamma", "300")
    changed(browser, metrics_before, "the run with Gamma = 300")
    names = trace_names(browser)
    assert "e" in names and any(name.startswith("pin 1:") and "eps=0.005" in name for name in names)
    assert trace(browser, "pin 1: eps=0.005") != trace(browser, "e")
    type_into(browser.find_element(By.ID, "band-draws"), "10")
    browser.find_element(By.ID, "band-run").click()
    share = wait_for(lambda: text_of(browser, "band-share"), timeout=120, what="the band")
    assert re.search(r"\d+ of 10 draws within ±2 N .*share \d+ %", share)
    assert browser.execute_script("return document.querySelector('#band-graph .js-plotly-plot').data.length") >= 2
    browser.find_element(By.ID, "clear-pins").click()
    wait_for(lambda: not any(n.startswith("pin") for n in trace_names(browser)), what="the pins to go")


def test_the_exported_package_runs_to_the_page_max_error(browser, downloads):
    shown = page_max_error(browser)
    type_into(browser.find_element(By.ID, "export-name"), "webtune")
    browser.find_element(By.ID, "export-ssp").click()
    package = wait_for(lambda: next(iter(downloads.glob("*_webtune.ssp")), None), what="the download")
    wait_for(lambda: not list(downloads.glob("*.crdownload")), what="the download to finish")
    assert cli_max_error(str(package), "--scenario", "webtune") == shown
    type_into(browser.find_element(By.ID, "export-name"), "fig3")
    browser.find_element(By.ID, "export-ssp").click()
    assert "already has a scenario" in wait_for(lambda: text_of(browser, "export-refusal"), what="the refusal")


def test_a_failure_shows_message_and_time_and_the_server_keeps_serving(browser):
    set_parameter(browser, "reference.offset", "20000")
    failure = wait_for(lambda: text_of(browser, "failure"), what="the failure")
    assert "ChamberVolumeError" in failure and re.search(r"at t = 0\.\d+ s", failure)
    assert trace(browser, "e") and len(trace(browser, "e")) > 10
    set_parameter(browser, "reference.offset", "1200")
    wait_for(lambda: browser.find_elements(By.ID, "ok"), what="a good run after the failure")


def test_two_tabs_do_not_see_each_other(browser, server):
    first = browser.current_window_handle
    browser.switch_to.new_window("tab")
    open_page(browser, server)
    assert element(browser, "real", "controller.eps").get_attribute("value") == "0.01"
    metrics_before = text_of(browser, "metrics")
    set_parameter(browser, "controller.eps", "0.02")
    changed(browser, metrics_before, "the second tab's run")
    assert "controller.eps = 0.02" in text_of(browser, "status")
    second = browser.current_window_handle
    browser.switch_to.window(first)
    assert element(browser, "real", "controller.eps").get_attribute("value") == "0.005"
    status_before = text_of(browser, "status")
    set_parameter(browser, "controller.a", "12")
    wait_for(lambda: text_of(browser, "status") != status_before and "controller.a = 12" in
             text_of(browser, "status"), what="the first tab's run")
    status = text_of(browser, "status")
    assert "controller.eps = 0.005" in status and "0.02" not in status
    browser.switch_to.window(second)
    assert "controller.a" not in text_of(browser, "status")
    browser.close()
    browser.switch_to.window(first)


#: The fields whose values must be readable, and a longer value each is likely to hold.
FIELDS = {"step": "0.00025", "stop": "10.5", "band-draws": "1000", "band-percent": "12.5", "band-seed": "123456",
          "tune-draws": "100", "tune-percent": "12.5", "tune-seed": "123456", "tune-trials": "1000",
          "tune-stop": "10.5", "export-name": "tuned_1"}
MEASURE = """
const field = document.getElementById(arguments[0]);
const style = getComputedStyle(field);
const context = document.createElement('canvas').getContext('2d');
context.font = style.font || `${style.fontStyle} ${style.fontWeight} ${style.fontSize} ${style.fontFamily}`;
const inner = field.clientWidth - parseFloat(style.paddingLeft) - parseFloat(style.paddingRight);
return [inner, context.measureText(field.value).width, context.measureText(arguments[1]).width];
"""


def test_the_fields_are_wide_enough_to_read_their_values(browser):
    for id_, longer in FIELDS.items():
        inner, value, sample = browser.execute_script(MEASURE, id_, longer)
        assert inner >= max(value, sample) > 0, f"{id_}: {inner:.0f} px for text of {max(value, sample):.0f} px"
    browser.execute_script("document.querySelectorAll('details').forEach(d => d.open = true)")
    element(browser, "tune", "controller.eps").find_element(By.TAG_NAME, "input").click()
    inner, value, _ = browser.execute_script(MEASURE, element(browser, "range", "controller.eps").get_attribute("id"),
                                             "")
    assert inner >= value > 0 and element(browser, "range", "controller.eps").get_attribute("value") == "0.001:0.1"
    element(browser, "tune", "controller.eps").find_element(By.TAG_NAME, "input").click()  # untick it again
    wait_for(lambda: not element(browser, "range", "controller.eps").is_displayed(), what="the range to hide")


def test_f_and_e_have_different_colours_and_the_error_a_log_panel(browser):
    colours, log = browser.execute_script(
        "const g = document.querySelector('#graph .js-plotly-plot');"
        "const colour = n => g._fullData.find(t => t.name === n).line.color;"
        "const axis = g._fullData.find(t => t.name === '|e|').yaxis;"
        "return [[colour('F'), colour('e')], g._fullLayout['yaxis' + axis.slice(1)].type];")
    assert colours[0] != colours[1] and all(colours)
    assert log == "log"


def test_the_controllers_model_is_labelled_as_the_controllers(browser):
    def label(key):
        return browser.execute_script("return arguments[0].closest('.control').querySelector('.name').textContent",
                                      element(browser, "real", key))

    assert label("controller.ks") == "model: ks [N/m]" and label("plant.ks") == "ks [N/m]"
    assert label("controller.eps") == "eps [s]"
    assert "the controller's model of the actuator" in browser.find_element(By.ID, "controls").text


def test_tune_runs_to_completion_and_sets_the_sliders(browser, root, tmp_path):
    status_before = text_of(browser, "status")
    choose(browser, "controller.saturate_output", "true")  # the paper's law within the valve's ±10 V
    wait_for(lambda: "controller.saturate_output = true" in text_of(browser, "status") != status_before,
             what="the run with the output saturated")
    browser.find_element(By.ID, "pin").click()
    wait_for(lambda: "1 pinned" in text_of(browser, "pin-count"), what="the pin")
    tick = element(browser, "tune", "controller.a").find_element(By.TAG_NAME, "input")
    tick.click()
    assert element(browser, "range", "controller.a").get_attribute("value") == "1:100"  # the slider's span
    for id_, value in (("tune-draws", "0"), ("tune-trials", "5"), ("tune-stop", "2.5")):
        type_into(browser.find_element(By.ID, id_), value)
    before = slider_position(browser, "controller.a")
    browser.find_element(By.ID, "tune-run").click()
    line = wait_for(lambda: text_of(browser, "tune-line"), timeout=300, what="the tuning's result")
    assert re.fullmatch(r"best: --set controller\.eps=0\.005 .*--set controller\.saturate_output=true "
                        r"--set controller\.a=(\S+) \(worst max \|e\| \S+ N over 5 cases at h = 0\.0001 s\)", line)
    tuned = re.search(r"--set controller\.a=(\S+) ", line).group(1)
    assert text_of(browser, "tune-progress").startswith("done: 5 trials over 5 cases (fig3, fig6, uncertain, HF fig3")
    wait_for(lambda: element(browser, "real", "controller.a").get_attribute("value") == tuned, what="the field")
    wait_for(lambda: abs(slider_position(browser, "controller.a") - math.log10(float(tuned))) < 0.02,
             what="the slider to move to the result")
    assert slider_position(browser, "controller.a") != before
    wait_for(lambda: f"controller.a = {tuned}" in text_of(browser, "status"), what="the redraw with the result")
    screenshot(browser, root, tmp_path)
    tick.click()
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []
