"""The reconstructed PIOBC's two parameter sets: the packages' default, and the paper's gains.

The PIOBC packages (``EHSForceControl_PIOBC.ssp``, ``EHSForceControlHF_PIOBC.ssp``) bind, in every
scenario, the gains and time units ``ehsfmu tune`` found at h = 1e-4 s
(:data:`ehsfmu.studies.baselines.TUNED_PIOBC`) with the output limited to ±10 V: that loop runs to
the stop in Gauss-Seidel and in Jacobi engines (libcosim, OMSimulator, fmpy's ``simulate_ssp``),
where every connection adds a step of delay. The paper's gains (Sec. V-A, the defaults of
:class:`ehsfmu.models.parameters.PIOBCParameters` and of the FMU) cannot hold that delay: under
Jacobi the loop drives the plant into its chamber-volume limit (t = 0.2205 s at h = 1e-4 s).

What is stated "with the paper's gains" sets them explicitly, with :func:`paper_piobc`; the
packages carry the same values as ``resources/<scenario>/PIOBC_paper.ssv`` (and
``PIOBC_HF_paper.ssv``), named ``controller.<variable>``, for ``--parameters``.
"""
from __future__ import annotations

from ..models.parameters import PIOBCParameters

__all__ = ["PAPER_FIELDS", "paper_piobc"]

#: The fields of the paper's set: observer gains, backstepping gains, time units and the output limit.
PAPER_FIELDS = ("L1_1", "L1_2", "L1_3", "L2_3", "k1", "k2", "k3", "control_time_unit", "observer_time_unit",
                "saturate_output", "Vmax")


def paper_piobc(limited: bool = False) -> dict:
    """The paper's PIOBC set as ``--set`` values (``controller.<field>``).

    ``limited`` keeps the output within ±Vmax, as the saturated scenario and the realistic actuator's
    packages do (the paper's plant: unlimited, as in the paper).
    """
    paper = PIOBCParameters()
    values = {f"controller.{name}": getattr(paper, name) for name in PAPER_FIELDS}
    values["controller.saturate_output"] = limited
    return values
