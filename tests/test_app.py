"""The tuning page's server side without a browser: decimation, controls and ranges, runs, band, export."""
from __future__ import annotations

import io
import math
import zipfile

import numpy as np
import pytest

pytest.importorskip("dash", reason="the tuning page needs the [app] extra (dash)")

from ehsfmu.app.band import ErrorEnvelope, draw_parameters, run_band  # noqa: E402
from ehsfmu.app.export import check_scenario_name, ssv_text, tuned_package  # noqa: E402
from ehsfmu.app.session import TRACE_BUCKETS, Control, controls_of, decimate_min_max, open_system  # noqa: E402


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
