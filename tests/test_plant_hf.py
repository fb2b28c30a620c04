"""The higher-fidelity plant: pure model (tier 1) and swapped into the packages (tier 3)."""
from __future__ import annotations

import copy
import math
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from ehsfmu.models.control import HOSMC
from ehsfmu.cosim.master import simulate_ssp
from ehsfmu.models.parameters import ControllerParameters, PlantHFParameters, PlantParameters, ReferenceParameters
from ehsfmu.models.plant import ChamberVolumeError, Plant
from ehsfmu.models.plant_hf import PlantHF, edge_coefficients, hf_rhs, orifice, rest_pressures
from ehsfmu.models.reference import reference_signal
from ehsfmu.cosim.ssp import NS
from ehsfmu.studies.piobc_sets import paper_piobc

P = PlantHFParameters()
#: The limit in which the model is the paper's: eq. (3) flows, infinite valve bandwidth, an input range
#: that never saturates, no leakage, no Coulomb friction (end stops are 10 cm away, never reached).
LIMIT = dict(linear_flow=True, valve_dynamics=False, valve_input_range=1e4, leakage=0.0, coulomb_friction=0.0)


def _loop(plant, stop, h=1e-4):
    controller, reference = HOSMC(ControllerParameters()), ReferenceParameters()
    n = int(round(stop / h))
    force = np.empty(n + 1)
    for k in range(n + 1):
        force[k] = plant.outputs()["F"]
        v_in = controller.sample(force[k], reference_signal(k * h, reference))
        if k < n:
            plant.advance(h, v_in)
            controller.advance(h)
    return force


# --- tier 1 ---------------------------------------------------------------------------------

def test_orifice_law_is_turbulent_far_from_zero_and_laminar_and_smooth_near_it():
    lam = 1e5
    assert orifice(1e7, lam) == pytest.approx(math.sqrt(1e7), rel=0.01)
    assert orifice(-1e7, lam) == -orifice(1e7, lam)
    assert orifice(1.0, lam) == pytest.approx(1.0 / math.sqrt(lam), rel=1e-5)
    slopes = [(orifice(d + 1e-3, lam) - orifice(d - 1e-3, lam)) / 2e-3 for d in (-1.0, 0.0, 1.0)]
    assert max(slopes) - min(slopes) < 1e-4 * max(slopes)


def test_rest_pressures_balance_the_piston_and_straddle_mid_supply():
    head, rod = rest_pressures(P)
    a = P.actuator
    assert head * a.A1 == pytest.approx(rod * a.A2, rel=1e-12)
    assert head + rod == pytest.approx(P.Ps + P.Pt, rel=1e-12)
    assert P.Pt < head < rod < P.Ps


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_edge_flow_gains_are_those_of_eq_3_at_the_rest_pressures(direction):
    head, rod = rest_pressures(P)
    edges = edge_coefficients(P)
    a = P.actuator
    params = PlantHFParameters(valve_dynamics=False)
    dv = 1e-6 * direction

    def chamber_rates(v_in):
        # with the piston at rest, dP/dt * V / beta is the flow into chamber 1 and out of chamber 2
        rates = hf_rhs(0.0, (0.0, 0.0, head, rod, 0.0, 0.0), v_in, params, edges)
        beta = a.beta_e * -math.expm1(-head / params.cavitation_pressure)
        beta2 = a.beta_e * -math.expm1(-rod / params.cavitation_pressure)
        return rates[2] * a.V01 / beta, -rates[3] * a.V02 / beta2

    (q1, q2), (q1_0, q2_0) = chamber_rates(dv), chamber_rates(0.0)  # the difference removes the leakage
    gain1, gain2 = (q1 - q1_0) / dv, (q2 - q2_0) / dv
    expected = (a.K, a.K / a.gamma) if direction > 0 else (a.gamma * a.K, a.K)
    assert gain1 == pytest.approx(expected[0], rel=1e-9)
    assert gain2 == pytest.approx(expected[1], rel=1e-9)


def test_in_the_limit_the_closed_loop_on_the_hf_plant_is_the_papers():
    # Same equations, pressures carried at 1e7 Pa (absolute) instead of 0: the difference is rounding,
    # about 1e-9 Pa per operation, far below the 1e-6 N bound (measured 1.5e-11 N over 5 s).
    paper = _loop(Plant(PlantParameters()), 3.0)
    limit = _loop(PlantHF(PlantHFParameters(**LIMIT)), 3.0)
    assert np.abs(limit - paper).max() <= 1e-6
    assert np.abs(paper).max() > 1000.0


def test_pressures_stay_between_zero_and_supply_under_a_violent_input():
    plant = PlantHF(P)
    low, high = math.inf, -math.inf
    for k in range(6000):
        plant.advance(1e-4, 10.0 if (k // 500) % 2 == 0 else -10.0)
        out = plant.outputs()
        low, high = min(low, out["P1"], out["P2"]), max(high, out["P1"], out["P2"])
    assert 0.0 < low and high <= 1.01 * P.Ps
    assert all(math.isfinite(v) for v in plant.outputs().values())


def test_the_end_stop_holds_the_piston_under_full_opening():
    # Full opening moves the rod at about 15 mm/s: a stop 1 cm out is reached in under a second.
    params = PlantHFParameters(L_max=0.01)
    plant = PlantHF(params)
    for _ in range(15000):
        plant.advance(1e-4, 10.0)
    out = plant.outputs()
    assert params.L_max < out["L"] < params.L_max + 0.002
    assert abs(out["v"]) < 1e-3
    assert out["P1"] <= 1.01 * params.Ps


def test_spool_follows_a_second_order_step_response():
    plant = PlantHF(PlantHFParameters(Ps=1e6))
    positions = []
    for _ in range(300):
        plant.advance(1e-4, 5.0)
        positions.append(plant.outputs()["xv"])
    zeta = P.valve_damping
    overshoot = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta ** 2))
    assert max(positions) == pytest.approx(0.5 * (1.0 + overshoot), rel=0.01)
    assert positions[-1] == pytest.approx(0.5, rel=0.01)


def test_the_spool_saturates_at_the_input_range():
    plant = PlantHF(PlantHFParameters(valve_dynamics=False))
    plant.advance(1e-4, 25.0)
    assert plant.outputs()["xv"] == 1.0


def test_invalid_hf_parameters_name_the_field():
    with pytest.raises(ValueError, match=r"^Ps = 1000.0, Pt = 100000.0 are invalid: allowed Ps > 1.69278 \* Pt"):
        PlantHFParameters(Ps=1e3, Pt=1e5)
    with pytest.raises(ValueError, match=r"L_min = .* are invalid"):
        PlantHFParameters(L_min=-0.5)
    with pytest.raises(ValueError, match=r"^valve_bandwidth = -1.0 is invalid"):
        PlantHFParameters(valve_bandwidth=-1.0)


def test_without_end_stops_the_chamber_singularity_is_an_error_not_a_nan():
    params = PlantHFParameters(stop_stiffness=1e-9, stop_damping=0.0, L_max=0.12)
    plant = PlantHF(params)
    with pytest.raises(ChamberVolumeError):
        for _ in range(100000):
            plant.advance(1e-4, 10.0)


# --- tier 3 -------------------------------------------------------------------------------

def _without(root, name):
    root = copy.deepcopy(root)
    elements = root.find("ssd:System/ssd:Elements", NS)
    elements.remove(next(c for c in elements if c.get("name") == name))
    return ET.tostring(root)


@pytest.mark.parametrize("kind", ["", "_PIOBC", "_PI"])
def test_the_hf_packages_swap_only_the_plant_component(root, kind):
    paper = ET.parse(root / "ssp" / f"EHSForceControl{kind}.ssd").getroot()
    hf = ET.parse(root / "ssp" / f"EHSForceControlHF{kind}.ssd").getroot()
    controller = next(c for c in hf.iter(f"{{{NS['ssd']}}}Component") if c.get("name") == "controller")
    (binding,) = controller.iter(f"{{{NS['ssd']}}}ParameterBinding")
    # HOSMC and PIOBC: their set with the output limited to the valve's ±10 V (the PI's default already)
    own = {"": "HOSMC_HF", "_PIOBC": "PIOBC_HF", "_PI": "PI"}[kind]
    assert binding.get("source") == f"resources/fig3/{own}.ssv"
    binding.set("source", f"resources/fig3/{own.removesuffix('_HF')}.ssv")
    assert _without(hf, "plant") == _without(paper, "plant")
    plant = next(c for c in hf.iter(f"{{{NS['ssd']}}}Component") if c.get("name") == "plant")
    assert plant.get("source") == "resources/EHSPlantHF.fmu"


@pytest.mark.fmu
def test_in_the_limit_the_hf_package_co_simulates_the_papers_result(built):
    overrides = {f"plant.{k}": v for k, v in LIMIT.items()} | {"controller.saturate_output": False}
    paper = simulate_ssp(built / "ssp" / "native" / "EHSForceControl.ssp", "fig3", stop=2.5)
    hf = simulate_ssp(built / "ssp" / "native" / "EHSForceControlHF.ssp", "fig3", parameters=overrides, stop=2.5)
    assert np.abs(hf["plant.F"] - paper["plant.F"]).max() <= 1e-6
    assert np.abs(hf["plant.Fh"] - paper["plant.Fh"]).max() <= 1e-5


@pytest.mark.fmu
@pytest.mark.parametrize("kind", ["", "_PI"])
def test_hosmc_and_pi_run_on_the_hf_plant(built, kind):
    result = simulate_ssp(built / "ssp" / "native" / f"EHSForceControlHF{kind}.ssp", "fig3", stop=0.5)
    assert np.all(np.isfinite(result["plant.F"])) and np.abs(result["plant.xv"]).max() <= 1.0
    assert result["plant.P1"].min() > 0.0


@pytest.mark.fmu
def test_the_reconstructed_piobc_fails_on_the_hf_plant_with_a_clear_error(built):
    from ehsfmu.cosim.master import CoSimulationError

    with pytest.raises(CoSimulationError, match=r"controller failed in doStep at t = 0\.0\d+ s: ChamberVolumeError") as info:
        simulate_ssp(built / "ssp" / "native" / "EHSForceControlHF_PIOBC.ssp", "fig3", stop=0.5,
                     parameters=paper_piobc())
    assert info.value.component == "controller" and len(info.value.result) > 100
