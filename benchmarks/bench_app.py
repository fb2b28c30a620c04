"""Tuning page latency: slider release to redrawn plot in headless Chromium, the 50-draw band, Tune.

    python benchmarks/bench_app.py [--ssp ssp/native/EHSForceControl.ssp] [--moves 15] [--draws 50] [--tune a,b]

Starts ``ehsfmu app`` on the package (fig3, h = 1e-4 s, 10 s: the page's defaults), opens it
in the distribution's headless Chromium, and releases the ε slider at alternating positions.
Per move, from the browser's clocks (Resource Timing of the Dash requests, Plotly's
``plotly_afterplot`` event) and the page's own timing line:

- total: mouse release to the end of the redraw;
- server: time to first byte of the redraw request (run + decimation + figure + JSON);
  the run, decimation and figure parts as the server reports them;
- transfer: the rest of that request (download of the figure) plus the slider-to-text
  round trip that precedes it;
- drawing: end of the response to ``plotly_afterplot``.

Then the Monte-Carlo band of 50 draws (±20 % on beta_e, K, m, c, ks) on 2 workers: from the
click to the drawn band. Prints medians and the spread (min, max).

Then **Tune** with the page's defaults (2 draws, 4 s runs, 40 trials, the page's h) on the parameters
of ``--tune`` (default the sliding surface's a and Gamma, the output saturated to the valve's range
so that the paper's law can be feasible): from the click to the first progress line, to the result
line, and to the fields set and the loop redrawn; then a second Tune cancelled once its runs
started: from the click on Cancel to the page saying so.
"""
from __future__ import annotations

import argparse
import json
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--window-size=1500,1100")
PROBE = """
window.__bench = {release: 0, drawn: 0};
for (const kind of ['pointerup', 'mouseup']) {
    document.addEventListener(kind, () => { window.__bench.release = performance.now(); }, true);
}
document.querySelector('#graph .js-plotly-plot').on('plotly_afterplot',
    () => { window.__bench.drawn = performance.now(); });
performance.clearResourceTimings();
performance.setResourceTimingBufferSize(10000);
"""
TIMING = re.compile(r"server (\d+) ms: run (\d+) ms, decimation ([\d.]+) ms, figure ([\d.]+) ms")


def wait_for(condition, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            value = condition()
        except Exception:
            value = None
        if value:
            return value
        time.sleep(0.02)
    raise TimeoutError("the page did not answer")


def summary(name, values, unit="ms"):
    return (f"{name:<34} median {statistics.median(values):7.1f} {unit}   min {min(values):7.1f}   "
            f"max {max(values):7.1f}")


def _element(driver, kind, key):
    return driver.execute_script("return document.getElementById(arguments[0])",
                                 json.dumps({"key": key, "type": kind}, separators=(",", ":")))


def _saturate_output(driver) -> None:
    """controller.saturate_output = true through its dropdown, and the rerun."""
    from selenium.webdriver.common.by import By

    driver.execute_script("document.querySelectorAll('details').forEach(d => d.open = true)")
    before = driver.find_element(By.ID, "status").text
    _element(driver, "other", "controller.saturate_output").click()
    option = wait_for(lambda: next(o for o in driver.find_elements(By.CSS_SELECTOR, "label.dash-dropdown-option")
                                   if o.find_element(By.TAG_NAME, "input").get_attribute("value") == "true"))
    option.click()
    wait_for(lambda: driver.find_element(By.ID, "status").text != before)


def bench_tune(driver, keys: list[str]) -> None:
    """Tune with the page's defaults on ``keys``: click to first progress, to result, to the redraw; and Cancel."""
    from selenium.webdriver.common.by import By

    _saturate_output(driver)
    for key in keys:
        _element(driver, "tune", key).find_element(By.TAG_NAME, "input").click()
    progress = driver.find_element(By.ID, "tune-progress")
    status = driver.find_element(By.ID, "status").text
    started = time.perf_counter()
    driver.find_element(By.ID, "tune-run").click()
    wait_for(lambda: "trials done" in progress.text, timeout=600)
    first = time.perf_counter() - started
    line = wait_for(lambda: driver.find_element(By.ID, "tune-line").text, timeout=1800)
    result = time.perf_counter() - started
    wait_for(lambda: driver.find_element(By.ID, "status").text != status, timeout=120)
    redrawn = time.perf_counter() - started
    print(f"Tune on {', '.join(keys)} with the page's defaults ({progress.text}):")
    print(f"  click -> first progress {first:.1f} s, -> result {result:.1f} s, "
          f"-> fields set and redrawn {redrawn:.1f} s")
    print(f"  {line}")
    driver.find_element(By.ID, "tune-run").click()
    wait_for(lambda: re.search(r"\(([1-9]\d*) runs", progress.text), timeout=600)
    asked = time.perf_counter()
    driver.find_element(By.ID, "tune-cancel").click()
    wait_for(lambda: progress.text.startswith("cancelled"), timeout=60)
    print(f"  a second Tune cancelled: click -> '{progress.text}' in {time.perf_counter() - asked:.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--ssp", type=Path, default=ROOT / "ssp" / "native" / "EHSForceControl.ssp")
    parser.add_argument("--moves", type=int, default=15)
    parser.add_argument("--draws", type=int, default=50)
    parser.add_argument("--tune", default="controller.a,controller.Gamma",
                        help="the parameters ticked for Tune, comma-separated (default: controller.a,controller.Gamma)")
    args = parser.parse_args()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen([sys.executable, "-m", "ehsfmu.cli", "app", str(args.ssp), "--port", str(port)],
                              stdout=subprocess.PIPE, text=True)
    print(server.stdout.readline().strip())
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tempfile.mkdtemp(prefix='bench-chromium-')}")
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    try:
        driver.get(f"http://127.0.0.1:{port}/")
        wait_for(lambda: driver.find_element(By.ID, "metrics").text)
        slider_id = json.dumps({"key": "controller.eps", "type": "slider"}, separators=(",", ":"))
        slider = wait_for(lambda: driver.execute_script("return document.getElementById(arguments[0])", slider_id))
        width = slider.size["width"]
        totals, servers, runs, decimations, figures, transfers, drawings, sizes = ([] for _ in range(8))
        for move in range(args.moves):
            driver.execute_script(PROBE)
            before = driver.find_element(By.ID, "metrics").text
            offset = int(width * (0.15 if move % 2 else -0.15)) + (move % 5)  # always a new value
            ActionChains(driver).move_to_element_with_offset(slider, offset, 0).click().perform()
            wait_for(lambda: driver.find_element(By.ID, "metrics").text != before
                     and driver.execute_script("return window.__bench.drawn > window.__bench.release"))
            time.sleep(0.3)  # let the last afterplot land
            bench = driver.execute_script("return window.__bench")
            requests = driver.execute_script(
                "return performance.getEntriesByType('resource').filter(e => e.name.includes('_dash-update-component'))"
                ".map(e => ({start: e.startTime, ttfb: e.responseStart - e.requestStart, end: e.responseEnd,"
                " size: e.transferSize}))")
            redraw = max(requests, key=lambda r: r["size"])  # the figure is the largest answer
            timing = TIMING.search(driver.find_element(By.ID, "timing").text)
            totals.append(bench["drawn"] - bench["release"])
            servers.append(redraw["ttfb"])
            runs.append(float(timing.group(2)))
            decimations.append(float(timing.group(3)))
            figures.append(float(timing.group(4)))
            drawings.append(bench["drawn"] - redraw["end"])
            transfers.append(totals[-1] - servers[-1] - drawings[-1])
            sizes.append(redraw["size"] / 1024)
        print(f"{args.ssp.name}, fig3, h = 1e-4 s, 10 s, {args.moves} slider releases on controller.eps:")
        print(summary("release -> redrawn plot (browser)", totals))
        print(summary("  server (time to first byte)", servers))
        print(summary("    run (co-simulation)", runs))
        print(summary("    decimation", decimations))
        print(summary("    figure built", figures))
        print(summary("  transfer + slider round trip", transfers))
        print(summary("  drawing (response -> afterplot)", drawings))
        print(summary("  figure answer size", sizes, "KiB"))

        draws = driver.find_element(By.ID, "band-draws")
        draws.send_keys(Keys.CONTROL, "a")
        draws.send_keys(Keys.BACKSPACE)
        draws.send_keys(str(args.draws), Keys.ENTER)
        started = time.perf_counter()
        driver.find_element(By.ID, "band-run").click()
        wait_for(lambda: driver.find_element(By.ID, "band-share").text, timeout=600)
        band = time.perf_counter() - started
        print(f"band of {args.draws} draws on the page (click -> drawn band): {band:.2f} s; "
              f"{driver.find_element(By.ID, 'band-share').text}")
        bench_tune(driver, args.tune.split(","))
    finally:
        driver.quit()
        server.terminate()
        server.wait()


if __name__ == "__main__":
    main()
