r"""Named sensor conditions: the load cells, ADCs and delays a rig has, by name.

A condition sets the ``sensor`` component of a closed-loop package
(:class:`ehsfmu.models.parameters.LoadCellParameters`) and tells the sampled-data design what
it is connected to (``controller.sensor_noise``, ``controller.measurement_delay``). The
design is told the standard deviation of the whole reading error, noise and quantization
together (a uniform quantization error of step :math:`q` has variance :math:`q^2/12`):

.. math::

    \sigma_{told} = \sqrt{\sigma^2 + q^2/12},\qquad d_{told} = d.

The conditions (a 16-bit ADC over ±20 kN has :math:`q = 40\,000/2^{16} = 0.610` N a count):

=============  ==============================================================================
``ideal``      a perfect sensor: the reading is the force (all sensor parameters zero)
``loadcell``   a good load cell: σ = 0.1 N (0.01 % of a 1 kN cell)
``noisy``      a noisy one: σ = 0.5 N (a long cable, an amplifier at high bandwidth)
``very-noisy`` σ = 2 N
``adc16``      a 16-bit ADC over ±20 kN, no other noise
``delay1``     one communication step of delay (conversion and bus)
``delayed``    two communication steps of delay
``rig``        a typical rig chain: σ = 0.5 N, one step of delay and the 16-bit ADC
=============  ==============================================================================
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["SensorCondition", "SENSOR_CONDITIONS", "ADC16_RESOLUTION", "sensor_condition", "sensor_settings"]

#: Quantization step of a 16-bit ADC over ±20 kN [N].
ADC16_RESOLUTION = 40000.0 / 2 ** 16


@dataclass(frozen=True)
class SensorCondition:
    """One named sensor: its noise, quantization and delay."""

    name: str
    description: str
    noise_std: float = 0.0
    resolution: float = 0.0
    delay_samples: int = 0

    @property
    def told_noise(self) -> float:
        """:math:`\\sigma_{told}` of the module docstring [N]: what the design is told."""
        return math.sqrt(self.noise_std ** 2 + self.resolution ** 2 / 12.0)

    @property
    def ideal(self) -> bool:
        return self.noise_std == 0.0 and self.resolution == 0.0 and self.delay_samples == 0

    def settings(self, seed: int | None = None, tell_controller: bool = True) -> dict[str, float | int]:
        """``component.parameter`` values for a package with a ``sensor`` (and a design-1 controller).

        ``seed`` sets the sensor's noise seed; ``tell_controller`` adds the design's
        ``sensor_noise`` and ``measurement_delay``.
        """
        values: dict[str, float | int] = {"sensor.noise_std": self.noise_std, "sensor.resolution": self.resolution,
                                          "sensor.delay_samples": self.delay_samples}
        if seed is not None:
            values["sensor.seed"] = seed
        if tell_controller:
            values["controller.sensor_noise"] = self.told_noise
            values["controller.measurement_delay"] = self.delay_samples
        return values


SENSOR_CONDITIONS = {c.name: c for c in (
    SensorCondition("ideal", "a perfect sensor: the reading is the force"),
    SensorCondition("loadcell", "a good load cell: noise 0.1 N", noise_std=0.1),
    SensorCondition("noisy", "a noisy load cell: noise 0.5 N", noise_std=0.5),
    SensorCondition("very-noisy", "a very noisy load cell: noise 2 N", noise_std=2.0),
    SensorCondition("adc16", "a 16-bit ADC over +-20 kN (0.61 N a count)", resolution=ADC16_RESOLUTION),
    SensorCondition("delay1", "one communication step of delay", delay_samples=1),
    SensorCondition("delayed", "two communication steps of delay", delay_samples=2),
    SensorCondition("rig", "a typical rig chain: noise 0.5 N, one step of delay, a 16-bit ADC over +-20 kN",
                    noise_std=0.5, resolution=ADC16_RESOLUTION, delay_samples=1),
)}


def sensor_condition(name: str) -> SensorCondition:
    """The condition called ``name``; a ``ValueError`` naming the known ones otherwise."""
    try:
        return SENSOR_CONDITIONS[name]
    except KeyError:
        raise ValueError(f"unknown sensor condition {name!r}: known are {', '.join(SENSOR_CONDITIONS)}") from None


def sensor_settings(name: str, seed: int | None = None, tell_controller: bool = True) -> dict[str, float | int]:
    """:meth:`SensorCondition.settings` of the condition called ``name``."""
    return sensor_condition(name).settings(seed, tell_controller)
