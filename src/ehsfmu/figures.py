"""Figures 2-6 of the paper (HO/HOSMC side) and the switching-law comparison.

Every figure shows the co-simulation of the SSP package (communication step h in the
title) beside the continuous-time solve of the same equations and parameters
(:mod:`ehsfmu.continuous`), so the cost of sampling is visible:

- Fig. 2: observer error of the force, :math:`|F - \\hat F|` (log scale), r = 1200 + 200 sin 2t;
- Fig. 3 and Fig. 6: responses to r = 1200 + 200 sin 2t and r = 1000 + 300 sin 5t;
- Fig. 4: tracking error :math:`e = r - F` for Fig. 3's reference;
- Fig. 5: valve voltage :math:`V_{in}` for Fig. 3's reference;
- switching: :math:`V_{in}` of the linear switching term (16) against the sign term (15).

The metrics of every run go in ``metrics.md`` (:func:`ehsfmu.metrics.markdown_table`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .continuous import simulate_closed_loop
from .master import simulate_ssp
from .metrics import markdown_table, tracking_metrics
from .scenarios import scenario_parameters

__all__ = ["write_figures", "SIGN_SWITCHING"]

#: Settings of the sign switching law compared in the switching figure.
SIGN_SWITCHING = {"controller.switching": 1, "controller.switching_gain": 5e6}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _cosim(ssp, scenario, step, stop, parameters=None):
    result = simulate_ssp(ssp, scenario=scenario, parameters=parameters, step=step, stop=stop)
    return {"time": result["time"], "r": result["reference.F_ref"], "F": result["plant.F"],
            "Fhat": result["controller.xhat1"], "Vin": result["controller.Vin"]}


def _continuous(ssp, scenario, stop, step):
    plant, controller, reference = scenario_parameters(ssp, scenario)
    sol = simulate_closed_loop(plant, controller, reference, stop_time=stop, output_step=step)
    return {"time": sol.time, "r": sol.reference[:, 0], "F": sol.x[:, 0], "Fhat": sol.xhat[:, 0],
            "Vin": sol.v_in}


def _metrics(run):
    return tracking_metrics(run["time"], run["r"], run["F"], run["Vin"])


def write_figures(outdir, ssp, step: float = 1e-4, stop: float = 10.0, log=print) -> list[Path]:
    """Run the paper's scenarios and write every figure and ``metrics.md`` into ``outdir``."""
    plt = _pyplot()
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    runs = {}
    for scenario in ("fig3", "fig6"):
        log(f"co-simulating {scenario} (h = {step:g} s, {stop:g} s) ...")
        runs[f"{scenario} co-simulation"] = _cosim(ssp, scenario, step, stop)
        log(f"solving {scenario} in continuous time ...")
        runs[f"{scenario} continuous"] = _continuous(ssp, scenario, stop, min(step, 1e-3))
    log("co-simulating fig3 with sign switching ...")
    runs["fig3 co-simulation, sign switching"] = _cosim(ssp, "fig3", step, stop, SIGN_SWITCHING)
    cosim3, cont3 = runs["fig3 co-simulation"], runs["fig3 continuous"]
    label_h = f"co-simulation, h = {step:g} s"
    written = []

    def save(fig, name):
        path = outdir / name
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(figsize=(8, 4))
    for run, label in ((cosim3, label_h), (cont3, "continuous")):
        ax.semilogy(run["time"], np.maximum(np.abs(run["F"] - run["Fhat"]), 1e-16), label=label)
    ax.set(xlabel="t [s]", ylabel="|F - F̂| [N]",
           title="Fig. 2: HO estimation error of F, r = 1200 + 200 sin 2t")
    ax.legend()
    save(fig, "fig2_estimation_error.png")

    for scenario, name, title in (("fig3", "fig3_response.png", "r = 1200 + 200 sin 2t"),
                                  ("fig6", "fig6_response.png", "r = 1000 + 300 sin 5t")):
        cosim, cont = runs[f"{scenario} co-simulation"], runs[f"{scenario} continuous"]
        fig, (top, zoom) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [2, 1]})
        for ax in (top, zoom):
            ax.plot(cosim["time"], cosim["r"], "k--", lw=1, label="reference r")
            ax.plot(cosim["time"], cosim["F"], label=f"F, {label_h}")
            ax.plot(cont["time"], cont["F"], ":", label="F, continuous")
            ax.set(xlabel="t [s]", ylabel="F [N]")
        zoom.set_xlim(0, 0.3)
        zoom.set_title("first 0.3 s")
        top.set_title(f"Fig. {scenario[-1]}: HOSMC response, {title}")
        top.legend(loc="lower right")
        save(fig, name)

    fig, (full, steady, exact) = plt.subplots(3, 1, figsize=(8, 8))
    for run, label in ((cosim3, label_h), (cont3, "continuous")):
        full.plot(run["time"], run["r"] - run["F"], label=label)
    for ax, run, label in ((steady, cosim3, label_h), (exact, cont3, "continuous")):
        mask = run["time"] >= 2.0
        ax.plot(run["time"][mask], (run["r"] - run["F"])[mask], color="C0" if run is cosim3 else "C1")
        ax.set(ylabel="e [N]", title=f"after 2 s, {label}")
    full.set(ylabel="e = r - F [N]", title="Fig. 4: tracking error, r = 1200 + 200 sin 2t")
    full.set_xlim(0, 0.5)
    exact.set_xlabel("t [s]")
    full.legend()
    save(fig, "fig4_tracking_error.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(cosim3["time"], cosim3["Vin"], label=label_h)
    ax.plot(cont3["time"], cont3["Vin"], ":", label="continuous")
    ax.set(xlabel="t [s]", ylabel="Vin [V]", title="Fig. 5: control input, r = 1200 + 200 sin 2t")
    ax.legend()
    save(fig, "fig5_control_input.png")

    sign = runs["fig3 co-simulation, sign switching"]
    tv_linear = _metrics(cosim3).total_variation_vin
    tv_sign = _metrics(sign).total_variation_vin
    fig, (full, zoom) = plt.subplots(2, 1, figsize=(8, 6))
    for ax in (full, zoom):
        ax.plot(sign["time"], sign["Vin"], lw=0.6,
                label=f"sign, Γsw = {SIGN_SWITCHING['controller.switching_gain']:g} N/s³ (TV {tv_sign:.3g} V)")
        ax.plot(cosim3["time"], cosim3["Vin"], label=f"linear Γs, Γ = 1000 /s (TV {tv_linear:.3g} V)")
        ax.set(xlabel="t [s]", ylabel="Vin [V]")
    full.set_title(f"Switching term: linear (16) vs sign (15), {label_h}; TV after 2 s")
    zoom_start = round(max(2.0, 0.6 * stop), 2)
    zoom.set_xlim(zoom_start, zoom_start + 0.05)
    window = (sign["time"] >= zoom_start) & (sign["time"] <= zoom_start + 0.05)
    lo, hi = sign["Vin"][window].min(), sign["Vin"][window].max()
    zoom.set_ylim(lo - 0.1 * (hi - lo + 1e-9), hi + 0.1 * (hi - lo + 1e-9))
    zoom.set_title(f"zoom on {zoom_start:.2f}-{zoom_start + 0.05:.2f} s")
    full.legend(loc="upper right")
    save(fig, "switching_linear_vs_sign.png")

    table = outdir / "metrics.md"
    header = (f"Metrics of the paper's nominal scenarios (co-simulation h = {step:g} s, "
              f"{stop:g} s; continuous solve rtol 1e-8).\n\n")
    table.write_text(header + markdown_table({name: _metrics(run) for name, run in runs.items()}))
    written.append(table)
    return written
