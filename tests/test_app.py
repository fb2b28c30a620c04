"""The tuning page's server side without a browser: decimation, controls and ranges, runs, band, export, Tune."""
from __future__ import annotations

import io
import re
import zipfile

import numpy as np
import pytest

pytest.importorskip("dash", reason="the tuning page needs the [app] extra (dash)")

from ehsfmu.app.band import ErrorEnvelope, draw_parameters, run_band  # noqa: E402
from ehsfmu.app.export import check_scenario_name, ssv_text, tuned_package  # noqa: E402
from ehsfmu.app.session import (TRACE_BUCKETS, Control, controls_of, decimate_abs_max, decimate_min_max,  # noqa: E402
                                open_system)
from page_texts import texts as _texts  # noqa: E402


# ---- tier 1: pure parts ------------------------------------------------------------------------------

def test_decimation_keeps_every_bucket_extremum_in_time_order():
    rng = np.random.default_rng(1)
    time = np.arange(100_001) * 1e-4
    values = np.sin(7 * time) + rng.normal(0, 0.1, time.size)
    values[12_345] = 50.0     # a spike a plain stride would miss
    values[77_777] = -40.0
    t, v = decimate_min_max(time, values, buckets=1000)
    assert len(t) <= 2000
    assert np.all(np.diff(t) >= 0)
    assert v.max() == values.max() == 50.0 and v.min() == values.min() == -40.0
    width = len(values) // 1000
    edges = [*range(0, 1000 * width, width), len(values)]
    for b in (0, 123, 999):
        chunk = values[edges[b]:edges[b + 1]]
        inside = (t >= time[edges[b]]) & (t <= time[edges[b + 1] - 1])
        assert set(v[inside]) == {chunk.min(), chunk.max()}


def test_decimation_leaves_short_traces_alone_and_survives_nan():
    time = np.arange(10.0)
    assert np.array_equal(decimate_min_max(time, time ** 2, buckets=100)[1], time ** 2)
    values = np.arange(1005.0)
    values[500:510] = np.nan
    t, v = decimate_min_max(np.arange(1005.0), values, buckets=100)
    assert len(t) == 200 and np.nanmax(v) == 1004.0 and np.isnan(v).any()


def test_a_value_outside_its_range_is_refused_with_the_range():
    eps = Control("controller.eps", "controller", "eps", "Real", "s", "", 0.01, 0.01, low=0.0, low_open=True)
    assert eps.parse("0.005") == 0.005
    for bad in ("0", "-1", "nan", "inf", "abc"):
        with pytest.raises(ValueError, match=r"controller\.eps.*allowed > 0, finite"):
            eps.parse(bad)
    switching = Control("controller.switching", "controller", "switching", "Integer", "", "", 0, 0,
                        choices={0: "linear", 1: "sign", 2: "saturation"})
    assert switching.parse("2") == 2
    with pytest.raises(ValueError, match="one of 0 .linear., 1 .sign., 2 .saturation."):
        switching.parse("3")
    with pytest.raises(ValueError, match="not an integer"):
        switching.parse("1.5")
    flag = Control("plant.saturate_valve", "plant", "saturate_valve", "Boolean", "", "", False, False)
    assert flag.parse("true") is True and flag.parse("false") is False
    with pytest.raises(ValueError, match="true or false"):
        flag.parse("maybe")


def test_draws_are_seeded_and_within_the_perturbation():
    nominal = {"plant.beta_e": 1.5e9, "plant.ks": 1.206e5}
    first = draw_parameters(nominal, 0.2, 200, seed=3)
    assert first == draw_parameters(nominal, 0.2, 200, seed=3)
    assert first != draw_parameters(nominal, 0.2, 200, seed=4)
    for name, value in nominal.items():
        drawn = np.array([d[name] for d in first])
        assert np.all(np.abs(drawn / value - 1.0) <= 0.2)
        assert drawn.min() < 0.9 * value and drawn.max() > 1.1 * value
    with pytest.raises(ValueError, match="0 < P < 100"):
        draw_parameters(nominal, 1.5, 10)


def test_error_envelope_of_blocks_equals_that_of_the_whole():
    columns = ["time", "reference.F_ref", "plant.F"]
    rng = np.random.default_rng(0)
    rows = np.column_stack([np.arange(10_001) * 1e-3, rng.normal(size=10_001), rng.normal(size=10_001)])
    whole, blocks = ErrorEnvelope(10_000, 100), ErrorEnvelope(10_000, 100)
    for sink in (whole, blocks):
        sink.open(columns)
    whole.consume(np.arange(10_001), rows)
    for start in range(0, 10_001, 4096):
        blocks.consume(np.arange(start, min(start + 4096, 10_001)), rows[start:start + 4096])
    assert np.array_equal(whole.low, blocks.low) and np.array_equal(whole.high, blocks.high)
    error = rows[:, 1] - rows[:, 2]
    assert whole.low.min() == error.min() and whole.high.max() == error.max()


def test_scenario_names_are_checked():
    assert check_scenario_name(" tuned_1 ") == "tuned_1"
    for bad in ("", "1abc", "a/b", "x" * 70, "a b"):
        with pytest.raises(ValueError, match="allowed a letter"):
            check_scenario_name(bad)
    with pytest.raises(ValueError, match="already has a scenario"):
        check_scenario_name("fig3", ["fig3", "fig6"])


def test_ssv_values_read_back_to_the_same_double(tmp_path):
    from fmpy.ssp.ssd import read_ssv

    values = {"eps": ("Real", 0.1 + 0.2), "switching": ("Integer", 2), "saturate_output": ("Boolean", True),
              "Vmax": ("Real", "10")}
    path = tmp_path / "set.ssv"
    path.write_text(ssv_text("set", values))
    read = {p.name: p.value for p in read_ssv(str(path)).parameters}
    assert float(read["eps"]) == 0.1 + 0.2 and read["switching"] in ("2", 2)
    assert str(read["saturate_output"]).lower() == "true" and float(read["Vmax"]) == 10.0


# ---- tier 3: the built native package --------------------------------------------------------------------

@pytest.fixture(scope="module")
def loaded(native_ssp):
    return open_system(native_ssp, None)


def test_every_parameter_of_every_fmu_is_a_control(native_ssp, loaded):
    from fmpy import read_model_description

    controls = {c.key: c for c in controls_of(native_ssp, loaded.system.tunables)}
    with zipfile.ZipFile(native_ssp) as archive:
        for component in loaded.system.system.components:
            description = read_model_description(io.BytesIO(archive.read(component.source)))
            for variable in description.modelVariables:
                if variable.causality == "parameter":
                    assert f"{component.name}.{variable.name}" in controls
    assert controls["controller.eps"].low == 0.0 and controls["controller.eps"].low_open
    assert controls["controller.switching"].choices == {0: "linear", 1: "sign", 2: "saturation"}
    assert set(controls["controller.disturbance_rejection"].choices) == {0, 1, 2}
    assert controls["controller.eps"].value == 0.01 and controls["controller.Gamma"].value == 1000.0
    assert controls["plant.saturate_valve"].type == "Boolean"


def test_runs_on_one_loaded_system_are_independent(loaded):
    from ehsfmu.cosim.master import simulate_ssp

    first = loaded.system.run(parameters={"controller.eps": 0.005}, step=1e-4, stop=0.5)
    loaded.system.run(parameters={"controller.Gamma": 10.0}, step=1e-4, stop=0.5)
    again = loaded.system.run(parameters={"controller.eps": 0.005}, step=1e-4, stop=0.5)
    fresh = simulate_ssp(loaded.system.system.path, parameters={"controller.eps": 0.005}, step=1e-4, stop=0.5)
    assert np.array_equal(first["plant.F"], again["plant.F"]) and np.array_equal(first["plant.F"], fresh["plant.F"])


def test_failure_keeps_the_rows_up_to_it(native_ssp):
    from ehsfmu.app.page import run_once

    outcome = run_once(str(native_ssp.resolve()), None, {"reference.offset": 20000.0}, 1e-4, 3.0)
    message, at = outcome["failure"]
    assert "ChamberVolumeError" in message and 0.0 < at < 3.0
    assert len(outcome["result"]) >= 2 and outcome["result"]["time"][-1] <= at + 1e-12
    again = run_once(str(native_ssp.resolve()), None, {}, 1e-4, 2.5)
    assert again["failure"] is None and again["metrics"].max_error < 10.0


def test_band_counts_and_names_failed_draws(loaded):
    # ±95 % of V01 draws chamber volumes that vanish for some draws: they are counted and named
    band = run_band(loaded.system, loaded.lock, {}, {"plant.V01": 3.079e-4}, 0.95, 6, 1e-4, 2.5, seed=1,
                    workers=2)
    assert band.draws == 6 and len(band.failures) + len(band.max_errors) == 6
    assert all("plant.V01 = " in text for text in band.failures)
    assert band.within == sum(e <= 2.0 for e in band.max_errors)
    finite = np.isfinite(band.low)
    assert finite.any() and np.all(band.low[finite] <= band.high[finite])


def test_exported_package_repeats_the_run(native_ssp, loaded, tmp_path, capsys):
    from ehsfmu.cli import main
    from ehsfmu.studies.metrics import MetricsSink

    parameters = {"controller.eps": 0.005, "controller.Gamma": 2000.0, "plant.saturate_valve": True,
                  "plant.Vmax": 30.0}
    metrics = MetricsSink()
    loaded.system.run(parameters=parameters, step=2e-4, stop=3.0, sinks=(metrics,))
    types = {"controller.eps": "Real", "controller.Gamma": "Real", "plant.saturate_valve": "Boolean",
             "plant.Vmax": "Real"}
    data = tuned_package(native_ssp, None, "mytune", {k: (types[k], v) for k, v in parameters.items()}, 2e-4, 3.0)
    copy = tmp_path / "tuned.ssp"
    copy.write_bytes(data)
    expected = f"max |e| after 2 s = {metrics.metrics.max_error:.4g} N"
    for extra in (["--scenario", "mytune"], []):
        assert main(["simulate", str(copy), *extra]) == 0
        out = capsys.readouterr().out
        assert expected in out and "15000 steps of 0.0002 s" in out
    with pytest.raises(ValueError, match="already has a scenario"):
        tuned_package(copy, "mytune", "mytune", {}, 1e-4, 10.0)
    names = zipfile.ZipFile(copy).namelist()
    assert "resources/mytune/HOSMC.ssv" in names and "resources/mytune/PI.ssv" in names
    ssd = zipfile.ZipFile(copy).read("SystemStructure.ssd").decode()
    # both engines' step annotations carry the exported step (our master and libcosim read osp's, OMSimulator oms')
    assert re.findall(r'<osp:FixedStepAlgorithm\s[^>]*baseStepSize="([^"]*)"', ssd) == ["0.0002"]
    assert re.findall(r'<oms:FixedStepMaster\s[^>]*stepSize="([^"]*)"', ssd) == ["0.0002"]


def test_a_run_exported_as_csv_is_the_text_simulate_writes(native_ssp, loaded, tmp_path):
    from ehsfmu.app.export import run_bytes
    from ehsfmu.cosim.results import write_csv

    result = loaded.system.run(parameters={"controller.eps": 0.02}, step=1e-4, stop=0.05)
    write_csv(result, tmp_path / "run.csv")
    assert run_bytes(result, ".csv") == (tmp_path / "run.csv").read_bytes()
    assert run_bytes(result[:0], ".csv").decode().strip() == ",".join(result.dtype.names)


def test_a_run_exported_as_parquet_reads_back_bit_for_bit_or_names_the_extra(native_ssp, loaded, monkeypatch):
    import sys

    from ehsfmu.app.export import run_bytes

    result = loaded.system.run(parameters={}, step=1e-4, stop=0.02)
    try:
        import pyarrow.parquet as pq
    except ImportError:
        pq = None
    if pq is not None:
        table = pq.read_table(io.BytesIO(run_bytes(result, ".parquet")))
        assert table.column_names == list(result.dtype.names)
        for name in result.dtype.names:
            assert np.array_equal(table.column(name).to_numpy(), result[name])
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # as on a machine without the parquet extra
    with pytest.raises(ValueError, match=r"Parquet output needs pyarrow \(pip install 'ehsfmu\[parquet\]'\)"):
        run_bytes(result, ".parquet")


def test_the_continuous_overlay_is_the_continuous_truth_of_the_pages_values(native_ssp):
    from ehsfmu.app.page import continuous_traces
    from ehsfmu.studies.continuous import simulate_closed_loop
    from ehsfmu.studies.scenarios import scenario_parameters

    values = {"controller.eps": 0.03, "controller.Gamma": 300.0}
    t, e = continuous_traces(str(native_ssp), None, values, 3.0)["e"]
    plant, controller, reference, _ = scenario_parameters(native_ssp, None, values)
    assert (controller.eps, controller.Gamma) == (0.03, 300.0)
    truth = simulate_closed_loop(plant, controller, reference, stop_time=3.0, output_step=1e-3)
    assert len(t) <= 2 * TRACE_BUCKETS and t[0] == 0.0 and abs(t[-1] - 3.0) < 0.01
    samples = np.rint(np.asarray(t, dtype=float) / 1e-3).astype(int)  # the points kept are output points
    np.testing.assert_allclose(e, truth.error[samples], rtol=0, atol=1e-6 * np.abs(truth.error).max())
    other = continuous_traces(str(native_ssp), None, {"controller.eps": 0.005}, 3.0)["e"][1]
    assert np.abs(other - e).max() > 1e-3 * np.abs(e).max()  # the page's values reach the solve


# ---- the page's figure and controls ------------------------------------------------------------------

def test_abs_decimation_keeps_each_bucket_greatest_magnitude():
    time = np.arange(10_001) * 1e-3
    values = np.sin(3 * time)
    values[4321] = -7.0
    t, v = decimate_abs_max(time, values, buckets=100)
    assert len(t) == 100 and np.all(np.diff(t) > 0) and np.all(v >= 0)
    assert v.max() == 7.0 and t[np.argmax(v)] == time[4321]
    assert np.array_equal(decimate_abs_max(time[:50], values[:50], buckets=100)[1], np.abs(values[:50]))


def test_f_and_e_are_drawn_in_different_colours_and_e_also_on_a_log_axis():
    from ehsfmu.app.page import figure

    t = np.linspace(0.0, 1.0, 11)
    traces = {"F_ref": (t, t), "F": (t, t), "e": (t, -t), "abs_e": (t, t + 1e-3), "Vin": (t, t)}
    shown = figure(traces, [], False, None)
    colours = {trace["name"]: trace["line"]["color"] for trace in shown["data"]}
    assert colours["F"] != colours["e"]
    axis = {trace["name"]: trace["yaxis"] for trace in shown["data"]}
    assert shown["layout"]["yaxis" + axis["|e|"][1:]]["type"] == "log"
    assert shown["layout"]["yaxis" + axis["e"][1:]]["type"] == "linear"



def test_the_controllers_model_is_labelled_as_the_controllers(native_ssp, loaded):
    from ehsfmu.app.page import controls_layout

    controls = controls_of(native_ssp, loaded.system.tunables)
    groups = {c.key: c.group for c in controls}
    assert {k for k, g in groups.items() if g == "nominal"} == {
        f"controller.{name}" for name in ("beta_e", "K", "A1", "A2", "V01", "V02", "m", "c", "ks")}
    assert groups["controller.eps"] == "" and groups["plant.ks"] != "nominal"
    controller, plant = (details for details in controls_layout(controls)
                         if _texts(details)[0].startswith(("controller", "plant")))
    texts = _texts(controller)
    heading = next(i for i, text in enumerate(texts) if text.startswith("the controller's model of the actuator"))
    assert texts.index("model: ks [N/m]") > heading > texts.index("eps [s]")
    assert "ks [N/m]" in _texts(plant) and not any(text.startswith("model:") for text in _texts(plant))


# ---- Tune: the callbacks in-process ------------------------------------------------------------------

GAINS = (("controller.Kp", "0.05:1"), ("controller.Ki", "1:200"))


@pytest.fixture(scope="module")
def pi_ssp(native_ssp):
    path = native_ssp.with_name("EHSForceControl_PI.ssp")
    assert path.is_file() and path.with_name("EHSForceControlHF_PI.ssp").is_file()
    return str(path.resolve())


def _tab(sid, package, parameters=None, step=1e-3, stop=3.0):
    """A tab whose last good run is the package with ``parameters``, as the redraw leaves it."""
    from ehsfmu.app.page import package_controls, parse_values, session, tab_run

    controls = package_controls(package, None)
    values = parse_values(controls, dict(parameters or {}))[0]
    state = session(sid)
    state.last = tab_run(package, None, controls, values, step, stop)
    return state


def _start(sid, gains=GAINS, draws="1", percent="20", seed="0", trials="20", stop="3"):
    from ehsfmu.app.tune_action import start_tune

    ids = [{"type": "tune", "key": key} for key, _ in gains]
    ranges = [{"type": "range", "key": key} for key, _ in gains]
    return start_tune(1, [["tune"]] * len(gains), ids, [text for _, text in gains], ranges, draws, percent, seed,
                      trials, stop, sid)


def _real_ids(package):
    from ehsfmu.app.page import package_controls

    return [{"type": "real", "key": c.key} for c in package_controls(package, None) if c.type == "Real"]


def _refusal(outcome) -> str:
    disabled, progress, result = outcome
    assert disabled is True and progress == ""
    return " ".join(_texts(result))


def test_tune_refuses_bad_fields_with_a_message_and_starts_nothing(pi_ssp):
    from ehsfmu.app.page import session

    assert "run the loop first" in _refusal(_start("tune-none"))
    state = _tab("tune-bad", pi_ssp)
    assert "tick the parameters to tune" in _refusal(_start("tune-bad", gains=()))
    assert "controller.Kp range 'abc': expected LOW:HIGH" in _refusal(_start("tune-bad", gains=(("controller.Kp",
                                                                                                   "abc"),)))
    assert "expected LOW < HIGH" in _refusal(_start("tune-bad", gains=(("controller.Kp", "2:1"),)))
    assert "allowed >= 0" in _refusal(_start("tune-bad", gains=(("controller.Kp", "-1:1"),)))
    assert "only the Real parameters" in _refusal(_start("tune-bad", gains=(("controller.saturate_output",
                                                                            "0:1"),)))
    assert "draws N = 'x': allowed a whole number 0 … 1000" in _refusal(_start("tune-bad", draws="x"))
    assert "P [%] = '100'" in _refusal(_start("tune-bad", percent="100"))
    assert "trials = '1'" in _refusal(_start("tune-bad", trials="1"))
    assert "stop = '2'" in _refusal(_start("tune-bad", stop="2"))
    assert "not a whole number of steps of 0.001 s" in _refusal(_start("tune-bad", stop="3.0005"))
    assert state.tuning is None and session("tune-bad").tuning is None


def test_the_best_so_far_in_words():
    from ehsfmu.app.tune_action import best_text
    from ehsfmu.studies.tuning import INFEASIBLE

    assert best_text(None) == "none yet"
    assert best_text((1.23456, {"controller.Kp": 0.51234, "controller.Ki": 84.25})) == \
        "worst max |e| 1.235 N at controller.Kp = 0.5123, controller.Ki = 84.25"
    assert best_text((INFEASIBLE + 3.0, {"controller.Kp": 1.0})) == "no point meets the constraints yet"


def test_tune_runs_in_the_background_and_gives_what_tune_gives(pi_ssp):
    import time

    from ehsfmu.app.page import run_once
    from ehsfmu.app.tune_action import poll_tune
    from ehsfmu.studies.tuning import Bound, default_cases, tune

    fixed = {"controller.Vmax": 9.0}  # a value changed on the page: held fixed, as --set
    state = _tab("tune-run", pi_ssp, fixed)
    started = time.monotonic()
    disabled, progress, _ = _start("tune-run", seed="3", trials="40")
    assert disabled is False and time.monotonic() - started < 2.0 and state.tuning.running  # not waiting for it
    assert run_once(pi_ssp, None, {}, 1e-3, 3.0)["failure"] is None  # a redraw meanwhile takes no lock of it
    seen, real_ids = [], _real_ids(pi_ssp)
    while True:
        progress, result, disabled, values = poll_tune(1, "tune-run", pi_ssp, real_ids)
        seen.append((state.tuning.runs, progress))
        if disabled:
            break
        assert time.monotonic() - started < 300, progress
        time.sleep(0.1)
    job = state.tuning
    assert job.error is None, job.error
    runs = [n for n, _ in seen]
    assert runs == sorted(runs) and len(set(runs)) >= 3 and runs[-1] == job.runs <= job.total
    assert any(re.match(rf"\d+ of {job.trials} trials done \(\d+ runs, at most {job.total}\), \d+\.\d s; best so far: ",
                        text) for _, text in seen)
    assert job.trials_done() == job.outcome["trials"] == job.trials <= 40
    assert progress.startswith(f"done: {job.trials} trials over 6 cases (fig3, fig6, uncertain, HF fig3, HF fig6, "
                               "draw 0)")
    expected = tune(default_cases(pi_ssp, draws=1, seed=3), [Bound("controller.Kp", 0.05, 1.0),
                                                              Bound("controller.Ki", 1.0, 200.0)],
                    steps=(1e-3,), fixed=fixed, seed=3, trials=40, stop=3.0, workers=1)
    assert job.outcome["line"] == expected.line() and "--set controller.Vmax=9.0 --set" in expected.line()
    assert _texts(result)[0] == expected.line()
    set_to = {i["key"]: v for i, v in zip(real_ids, values) if isinstance(v, str)}
    assert set_to == {key: repr(value) for key, value in expected.best.items()}
    for key, value in job.best[1].items():  # the best so far ends at the point reported, before its rounding
        assert value == pytest.approx(expected.best[key], rel=1e-5)
    again = poll_tune(2, "tune-run", pi_ssp, real_ids)
    assert not any(isinstance(v, str) for v in again[3])  # the fields take the result once


def test_cancel_stops_the_tuning_and_its_workers_within_seconds(pi_ssp):
    import time

    from ehsfmu.app.tuner import _group_alive
    from ehsfmu.app.tune_action import cancel_tune, poll_tune

    state = _tab("tune-cancel", pi_ssp)
    assert _start("tune-cancel", trials="5000", draws="8")[0] is False
    job = state.tuning
    deadline = time.monotonic() + 120
    while job.runs < 5:
        assert job.running and time.monotonic() < deadline, job.error
        time.sleep(0.1)
    assert _start("tune-cancel")[1] == "a tuning is running: Cancel it first"
    asked = time.monotonic()
    text = cancel_tune(1, "tune-cancel")
    assert time.monotonic() - asked < 3.0
    assert job.process.poll() is not None and not _group_alive(job.process.pid) and not job.running
    assert re.match(rf"cancelled after \d+ of {job.trials} trials \({job.runs} runs\), \d+\.\d s$", text)
    assert 4000 < job.trials <= 5000
    progress, result, disabled, values = poll_tune(1, "tune-cancel", pi_ssp, _real_ids(pi_ssp))
    assert disabled and progress == text and not any(isinstance(v, str) for v in values)
