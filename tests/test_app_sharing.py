"""The tuning page shared: its token, sessions kept apart, values posted straight to its callbacks, load.

Real HTTP against ``ehsfmu app`` served as a user starts it (a process of its own, a free port):
urllib for the token, and :class:`ehsfmu.app.client.PageClient`, which posts the callback
requests the browser posts, for the rest. docs/tuning-page.md, "Sharing the page".
"""
from __future__ import annotations

import copy
import math
import os
import re
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("dash", reason="the tuning page needs the [app] extra (dash)")

from ehsfmu.app.access import is_loopback, page_token, page_url  # noqa: E402
from ehsfmu.app.client import PageClient  # noqa: E402

pytestmark = pytest.mark.fmu

TOKEN_IN_URL = re.compile(r"\?token=([A-Za-z0-9_.~-]+)")
STOP = "3"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Served:
    """``ehsfmu app`` in a process of its own: its first line, and everything it printed after it."""

    def __init__(self, ssp, *options, env=None):
        self.port = _free_port()
        self.process = subprocess.Popen(
            [sys.executable, "-m", "ehsfmu.cli", "app", str(ssp), "--port", str(self.port), *options],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            env={**os.environ, **(env or {})})
        self.line = self.process.stdout.readline()
        self.printed: list[str] = []
        self._reader = threading.Thread(target=lambda: self.printed.extend(self.process.stdout), daemon=True)
        self._reader.start()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and self.process.poll() is None:
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=1):
                    break
            except OSError:
                time.sleep(0.1)

    @property
    def base(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def stop(self) -> str:
        self.process.terminate()
        self.process.wait(timeout=20)
        self._reader.join(timeout=5)
        return "".join(self.printed)


@pytest.fixture
def serve(native_ssp):
    started = []

    def start(*options, env=None):
        served = Served(native_ssp, *options, env=env)
        started.append(served)
        return served

    yield start
    for served in started:
        if served.process.poll() is None:
            served.stop()


@pytest.fixture(scope="module")
def page(native_ssp):
    """One tokenless loopback server for the tests of the callbacks; what it printed is checked at the end."""
    served = Served(native_ssp)
    yield served
    printed = served.stop()
    assert "Traceback" not in printed, printed


def _get(url: str, headers=None) -> tuple[int, str, dict]:
    request = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status, response.read().decode(), dict(response.headers)
    except urllib.error.HTTPError as error:
        return error.code, error.read().decode(), dict(error.headers)


# ---- the token ---------------------------------------------------------------------------------


def test_loopback_addresses_are_told_from_the_others():
    for host in ("127.0.0.1", "127.0.0.2", "::1", "[::1]", "localhost"):
        assert is_loopback(host), host
    for host in ("0.0.0.0", "::", "", "192.168.1.10", "10.0.0.1", "2001:db8::1", "no-such-host.invalid"):
        assert not is_loopback(host), host
    assert page_token("127.0.0.1", environ={}) is None
    generated = page_token("0.0.0.0", environ={})
    assert len(generated) >= 32 and generated != page_token("0.0.0.0", environ={})
    assert page_token("0.0.0.0", environ={"EHSFMU_APP_TOKEN": "x" * 20}) == "x" * 20
    assert page_token("127.0.0.1", "given-token-0123456789", environ={"EHSFMU_APP_TOKEN": "x" * 20}) == \
        "given-token-0123456789"
    with pytest.raises(ValueError, match="at least 16"):
        page_token("0.0.0.0", "short", environ={})
    with pytest.raises(ValueError, match="letters, digits"):
        page_token("0.0.0.0", "with space and more than 16", environ={})
    assert page_url("::1", 8050, "abc") == "http://[::1]:8050/?token=abc"
    assert page_url("127.0.0.1", 8050, None) == "http://127.0.0.1:8050/"
    assert page_url("0.0.0.0", 8050, "abc") == f"http://{socket.gethostname()}:8050/?token=abc"


def test_beyond_loopback_every_request_needs_the_token_the_server_prints(serve):
    # Bound to every address, but nothing is served without the token (the first request of this test
    # proves it): only this test, which read the token from the server's output, gets an answer.
    served = serve("--host", "0.0.0.0")
    found = TOKEN_IN_URL.search(served.line)
    assert found, served.line
    token = found.group(1)
    assert len(token) >= 32 and f":{served.port}/?token={token}" in served.line
    for path in ("/", "/_dash-layout", "/_dash-dependencies", "/_favicon.ico"):
        status, body, _ = _get(served.base + path)
        assert status == 403 and "needs its token" in body and "Traceback" not in body, (path, status, body)
    status, body, _ = _get(f"{served.base}/?token=not-{token}")
    assert status == 403 and "wrong token" in body
    status, body, _ = _get(served.base + "/_dash-layout", {"Authorization": "token wrong"})
    assert status == 403
    status, body, headers = _get(f"{served.base}/?token={token}")
    assert status == 200 and "<title>ehsfmu tuning</title>" in body
    cookie = headers["Set-Cookie"]
    assert cookie.startswith(f"ehsfmu-app-token-{served.port}={token}") and "HttpOnly" in cookie and \
        "SameSite=Lax" in cookie
    assert _get(served.base + "/_dash-layout", {"Cookie": f"ehsfmu-app-token-{served.port}={token}"})[0] == 200
    assert _get(served.base + "/_dash-dependencies", {"Authorization": f"token {token}"})[0] == 200
    client = PageClient(f"{served.base}/?token={token}").open()  # the callbacks carry the cookie, as the page's do
    answer = client.redraw(stop=STOP, **{"controller.eps": "0.02"})
    assert answer.status == 200 and "controller.eps = 0.02" in answer.text("status")
    refused = PageClient(served.base + "/")
    with pytest.raises(RuntimeError, match="HTTP 403"):
        refused.open()
    assert refused.post(client.body("graph.figure")).status == 403  # a callback without the token


def test_a_token_given_is_required_on_loopback_too_and_a_short_one_is_refused(serve, native_ssp):
    token = "given-by-option-0123456789"
    served = serve("--token", token)
    assert served.line.split()[-4] == f"http://127.0.0.1:{served.port}/?token={token}", served.line
    assert _get(served.base + "/")[0] == 403
    assert _get(f"{served.base}/?token={token}")[0] == 200
    from_environment = serve(env={"EHSFMU_APP_TOKEN": "from-the-environment-0123"})
    assert f"?token=from-the-environment-0123" in from_environment.line
    assert _get(from_environment.base + "/")[0] == 403
    assert _get(from_environment.base + "/?token=from-the-environment-0123")[0] == 200
    short = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "app", str(native_ssp), "--token", "abc",
                            "--port", str(_free_port())], capture_output=True, text=True, timeout=60)
    assert short.returncode == 2 and short.stdout == ""
    assert short.stderr.strip().splitlines() == [
        "ehsfmu app: error: --token: a token of 3 characters is too easily guessed: give at least 16, or none to "
        "have one generated"]


def test_on_loopback_a_request_for_another_host_name_is_refused(page):
    assert _get(page.base + "/")[0] == 200
    assert _get(f"http://localhost:{page.port}/")[0] == 200
    status, body, _ = _get(page.base + "/", {"Host": f"rebound.example:{page.port}"})
    assert status == 403 and "loopback address only" in body and "'rebound.example:" in body


# ---- sessions ------------------------------------------------------------------------------------


def test_two_sessions_tuning_at_once_never_see_each_others_values(page):
    first, second = PageClient(page.base + "/").open(), PageClient(page.base + "/").open()
    assert first.session != second.session
    answers = {}

    def tune(client, name, changes):
        client.redraw(stop=STOP)
        for value in changes:  # interleaved with the other session's redraws
            answers[name] = client.redraw(**value)

    threads = [threading.Thread(target=tune, args=(first, "first", [{"controller.eps": "0.02"},
                                                                     {"controller.Gamma": "300"}])),
               threading.Thread(target=tune, args=(second, "second", [{"controller.a": "12"},
                                                                       {"plant.ks": "1.3e5"}]))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    one, other = answers["first"].text("status"), answers["second"].text("status")
    assert "changed: controller.eps = 0.02, controller.Gamma = 300.0" in one and "controller.a" not in one \
        and "plant.ks" not in one, one
    assert "changed: controller.a = 12.0, plant.ks = 130000.0" in other and "controller.eps" not in other \
        and "controller.Gamma" not in other, other
    assert answers["first"].text("metrics") != answers["second"].text("metrics")
    # pins too belong to a session: a pin in the first leaves the second's plot without one
    first.set("pin", 1, "n_clicks")
    assert first.call("pins-version.data", [("pin", "n_clicks")]).status == 200
    assert "1 pinned" in first.redraw().text("pin-count")
    assert second.redraw(**{"controller.a": "13"}).text("pin-count") == ""
    names = [trace["name"] for trace in first.redraw().prop("graph", "figure")["data"]]
    assert any(name.startswith("pin 1: eps=0.02, Gamma=300.0") for name in names), names


# ---- values posted straight to the callbacks -------------------------------------------------------


@pytest.fixture(scope="module")
def tab(page):
    client = PageClient(page.base + "/").open()
    assert client.redraw(stop=STOP).status == 200
    return client


def _refusal_of(answer, key: str) -> str:
    return answer.text({"type": "refusal", "key": key})


@pytest.mark.parametrize("value, says", [
    (math.nan, "controller.eps = nan is out of range: allowed > 0, finite"),
    ("NaN", "controller.eps = 'NaN' is out of range: allowed > 0, finite"),
    ("abc", "controller.eps = 'abc' is not a number: allowed > 0, finite"),
    (-0.01, "controller.eps = -0.01 is out of range: allowed > 0, finite"),
    ("-1", "controller.eps = '-1' is out of range: allowed > 0, finite"),
    (math.inf, "controller.eps = inf is out of range: allowed > 0, finite"),
    (None, "controller.eps = None is not a number"),
    (True, "controller.eps = True is not a number"),
    ([1], "controller.eps = [1] is not a number"),
    ({"a": 1}, "controller.eps = {'a': 1} is not a number"),
    ("9" * 5000, "controller.eps = '99999"),
])
def test_a_bad_value_posted_is_refused_next_to_its_field(tab, value, says):
    answer = tab.redraw(**{"controller.eps": value})
    assert answer.status == 200, answer.body
    assert says in _refusal_of(answer, "controller.eps")
    assert len(_refusal_of(answer, "controller.eps")) < 200  # a long value is not repeated whole
    assert answer.text("status") == "1 value(s) refused: the plot shows the last good run"
    assert "graph" not in answer.response  # the last good plot stays
    assert "controller.eps = 0.02" in tab.redraw(**{"controller.eps": "0.02"}).text("status")


@pytest.mark.parametrize("key, value, says", [
    ("plant.m", -6.0, "plant.m = -6.0 is out of range: allowed > 0, finite"),
    ("controller.Gamma", -1e-9, "controller.Gamma = -1e-09 is out of range: allowed >= 0, finite"),
    ("plant.beta_e", 0, "plant.beta_e = 0 is out of range: allowed > 0, finite"),
    ("controller.switching", 1e308, "controller.switching = 1e+308 is out of range: allowed one of 0 (linear)"),
    ("controller.observer", 2.5, "controller.observer = 2.5 is not an integer"),
    ("controller.saturate_output", "maybe", "controller.saturate_output = 'maybe': allowed true or false"),
])
def test_a_value_outside_the_parameters_range_is_refused_with_the_range(tab, key, value, says):
    identity = {"type": "real" if key in tab.keys("real") else "other", "key": key}
    before = tab.value(identity)
    answer = tab.redraw(**{key: value})
    assert answer.status == 200 and says in _refusal_of(answer, key), _refusal_of(answer, key)
    assert "graph" not in answer.response
    assert tab.redraw(**{key: before}).text("status").startswith("EHSForceControl.ssp, scenario fig3")


def test_a_huge_value_allowed_by_the_range_runs_and_says_how_it_ended(tab):
    answer = tab.redraw(**{"controller.eps": 1e308})
    assert answer.status == 200 and "changed: controller.eps = 1e+308" in answer.text("status")
    answer = tab.redraw(**{"controller.eps": "0.01", "controller.Gamma": 1e308})
    assert answer.status == 200
    assert re.match(r"FMU failure at t = [\d.e-]+ s: controller failed .*not finite", answer.text("status"))
    answer = tab.redraw(**{"controller.Gamma": "1000"})
    assert answer.text("status").startswith("EHSForceControl.ssp, scenario fig3")


def _posted(tab, change):
    body = copy.deepcopy(tab.body("graph.figure"))
    change(body)
    return tab.post(body)


def test_what_the_page_never_posts_gets_a_message_and_nothing_runs(tab):
    def extra(identity):
        return lambda body: body["inputs"][0].append({"id": identity, "property": "value", "value": "1"})

    def state(index, value):
        return lambda body: body["state"][index].__setitem__("value", value)

    cases = [
        (extra({"type": "real", "key": "controller.nonsense"}),
         "not a parameter of EHSForceControl.ssp: 'controller.nonsense'; nothing was run"),
        (extra({"type": "real"}), "not a parameter of EHSForceControl.ssp: \"{'type': 'real'}\""),
        (state(-1, "../../etc/passwd"), "session id '../../etc/passwd' is not one this page makes: reload the page"),
        (state(-1, {"a": 1}), "session id {'a': 1} is not one this page makes"),
        (state(1, "/etc/passwd"), "package '/etc/passwd' is not served here: choose one of EHSForceControl.ssp"),
        (state(2, "nosuch"), "scenario 'nosuch' is not one of EHSForceControl.ssp: choose one of fig3"),
    ]
    for change, says in cases:
        answer = _posted(tab, change)
        assert answer.status == 200 and says in answer.text("status"), (says, answer.text("status"))
        assert set(answer.response) == {"status"}  # nothing else changes


@pytest.mark.parametrize("step, stop, field, says", [
    ("nan", "1", "step-refusal", "step = 'nan': allowed a finite number > 0"),
    ([1], "1", "step-refusal", "step = [1]: allowed a finite number > 0"),
    ("1e-4", None, "stop-refusal", "stop = None: allowed a finite number > 0"),
    ("-1", "1", "step-refusal", "step = '-1': allowed a finite number > 0"),
    ("1e-4", "1e308", "stop-refusal", "the page runs at most 2e+06"),
    (1e-9, 10, "stop-refusal", "stop = 10 s is 1e+10 steps of 1e-09 s: the page runs at most 2e+06"),
])
def test_a_bad_step_or_stop_time_is_refused_next_to_its_field(tab, step, stop, field, says):
    def change(body):
        body["inputs"][2]["value"], body["inputs"][3]["value"] = step, stop

    answer = _posted(tab, change)
    assert answer.status == 200 and says in answer.text(field), answer.text(field)
    assert "refused" in answer.text("status")


def test_a_request_that_is_no_callback_of_the_page_is_400_in_one_line(tab):
    for body, says in (("{not json", "ehsfmu app: 400 Bad Request"),
                       ({"inputs": []}, "ehsfmu app: not a request of this page: KeyError: 'output'"),
                       ({"output": "x.y", "outputs": {"id": "x", "property": "y"}, "inputs": [], "state": []},
                        "ehsfmu app: not a request of this page: KeyError")):
        answer = tab.post(body)
        assert answer.status == 400 and answer.body.startswith(says) and answer.body.count("\n") == 1, answer.body


def test_the_other_callbacks_refuse_what_the_page_never_posts(tab):
    tab.set("band-run", 1, "n_clicks")
    for keys, says in ((["plant.nosuch"], "refused: 'plant.nosuch' is not a Real plant parameter"),
                       ("plant.K", "refused: 'plant.K' is not a Real plant parameter"),
                       (["controller.eps"], "refused: 'controller.eps' is not a Real plant parameter")):
        tab.set("band-params", keys)
        answer = tab.call("band-poll.disabled", [("band-run", "n_clicks")])
        assert answer.status == 200 and answer.text("band-progress") == says + " of the package shown"
    tab.set("band-params", ["plant.K"])
    tab.set("band-draws", "1e308")
    answer = tab.call("band-poll.disabled", [("band-run", "n_clicks")])
    assert answer.text("band-progress") == "refused: draws N = '1e308': allowed a whole number 1 … 1000"
    tab.set("export-name", 5)
    tab.set("export-ssp", 1, "n_clicks")
    answer = tab.call("download.data", [("export-ssp", "n_clicks")])
    assert answer.status == 200 and answer.text("export-refusal").startswith("scenario name '5' is not text")
    tab.set("tune-run", 1, "n_clicks")
    tab.set("tune-trials", math.nan)
    answer = tab.call("tune-poll.disabled", [("tune-run", "n_clicks")])
    assert "refused: tick the parameters to tune" in answer.text("tune-result")
    # a callback that raises: the message in the status line (Dash's error handler), the server goes on
    body = tab.body("band-progress.children...band-summary", [("band-poll", "n_intervals")])
    body["state"][0]["value"] = "no such id!"
    answer = tab.post(body)
    assert answer.status == 200
    assert answer.text("status") == "refused: session id 'no such id!' is not one this page makes: reload the page"
    for _ in range(14):  # the pins a session keeps are bounded
        tab.set("pin", (tab.value("pin", "n_clicks") or 0) + 1, "n_clicks")
        answer = tab.call("pins-version.data", [("pin", "n_clicks")])
    assert answer.text("pin-count") == "12 pinned, the most kept: clear them to pin more"
    tab.set("clear-pins", 1, "n_clicks")
    tab.call("pins-version.data", [("clear-pins", "n_clicks")])
    assert tab.redraw(**{"controller.eps": "0.03"}).text("status").endswith("changed: controller.eps = 0.03")


def test_a_fault_in_a_callback_is_said_on_the_page_without_a_traceback():
    import types

    from dash._callback_context import context_value

    from ehsfmu.app.page import report_callback_error

    request = types.SimpleNamespace(updated_props={})  # what Dash's set_props writes into during a request
    token = context_value.set(request)
    try:
        assert report_callback_error(KeyError("a posted id")) is None  # None: the outputs stay as they were
    finally:
        context_value.reset(token)
    shown = request.updated_props["status"]["children"]
    assert shown.children == "the server could not answer: KeyError: 'a posted id'" and shown.id == "refused"


# ---- load ----------------------------------------------------------------------------------------


def _children(pid: int) -> list[int]:
    """The child processes of ``pid``, from each of its threads' ``children`` (a thread may end meanwhile)."""
    children = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            children += [int(c) for c in (task / "children").read_text().split()]
        except OSError:  # that thread has just ended
            pass
    return children


def _running(pid: int) -> bool:
    """Whether ``pid`` still runs: a process that has ended but was not yet reaped (state Z) does not."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _resident_mib(pid: int) -> float:
    """VmRSS of ``pid`` and of its children (the page's lanes, which run the redraws), in MiB."""
    total = 0.0
    for process in (pid, *_children(pid)):
        try:
            for line in Path(f"/proc/{process}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) / 1024.0
        except OSError:  # a lane that just ended
            pass
    return total


def test_the_lanes_end_when_the_server_is_killed(serve):
    """A server killed outright (SIGKILL: no handler of its own runs) leaves no lane behind: neither the lane
    that waits for a run nor the one whose run ends after the server, with a result nobody reads (its
    write to the full pipe would wait for ever)."""
    served = serve()
    client = PageClient(served.base + "/").open()
    assert client.redraw(stop=STOP).status == 200  # the lanes have run
    lanes = _children(served.process.pid)
    assert len(lanes) >= 1, "no lane process"
    def redraw_cut_short():
        try:
            client.redraw(stop="60")  # 6e5 steps, about 0.5 s: the server is killed meanwhile
        except OSError:  # its connection ends with the server (http.client's RemoteDisconnected among them)
            pass

    long_run = threading.Thread(target=redraw_cut_short, daemon=True)
    long_run.start()
    time.sleep(0.2)
    served.process.kill()
    served.process.wait(timeout=20)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_running(lane) for lane in lanes):
        time.sleep(0.2)
    assert not [lane for lane in lanes if _running(lane)], "a lane outlived the server"


def test_eight_sessions_redrawing_at_once_get_no_error_and_memory_levels_off(page):
    """No latency is asserted here (benchmarks/bench_page_load.py measures it): errors and memory only."""
    sessions, seconds = 8, 12.0
    errors, redraws, memory = [], [], []
    deadline = time.monotonic() + seconds

    def session(index):
        client = PageClient(page.base + "/").open()
        client.redraw(stop=STOP)
        n = 0
        while time.monotonic() < deadline:
            n += 1
            eps = f"{0.02 + 1e-5 * (index * 1000 + n):.6g}"  # never the default 0.01, which the status leaves out
            answer = client.redraw(**{"controller.eps": eps})
            if answer.status != 200 or f"controller.eps = {eps}" not in answer.text("status"):
                errors.append((answer.status, answer.text("status") or answer.body[:200]))
            redraws.append(index)

    threads = [threading.Thread(target=session, args=(i,)) for i in range(sessions)]
    for thread in threads:
        thread.start()
    while any(thread.is_alive() for thread in threads):
        memory.append(_resident_mib(page.process.pid))
        time.sleep(0.5)
    assert errors == []
    assert set(redraws) == set(range(sessions)) and len(redraws) >= 2 * sessions
    warm = memory[len(memory) // 3]
    assert max(memory[len(memory) // 3:]) - warm < 96, memory  # a few runs' rows in flight, no growth per redraw
    assert page.process.poll() is None and PageClient(page.base + "/").open().redraw(stop=STOP).status == 200
