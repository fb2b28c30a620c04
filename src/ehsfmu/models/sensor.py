r"""The load cell between the plant and the controller: noise, filter, bias, ADC and delay.

The sensor is sampled at the communication points :math:`t_k = t_0 + kh`: sample
:math:`k = 0` at the end of initialization, sample :math:`k` at the end of the
:math:`k`-th step, each from the force :math:`F_k` at its input then. Per sample:

.. math::

    x_k &= F_k + \sigma\,g_k                                  &&\text{noise (none when } \sigma = 0)

    y_k &= a_k\,y_{k-1} + (1 - a_k)\,x_k,\quad y_0 = x_0,\quad
           a_k = e^{-2\pi f_c h_k}                               &&\text{anti-alias filter (none when } f_c = 0)

    b_k &= y_k + \beta                                          &&\text{bias (none when } \beta = 0)

    c_k &= \min(\max(b_k, -F_{fs}), F_{fs})                     &&\text{ADC range (none when } F_{fs} = 0)

    r_k &= c_k - \operatorname{rem}(c_k, q)                     &&\text{quantization (none when } q = 0)

    F_{meas,k} &= r_{\max(k-d,\,0)}                              &&\text{delay of } d \text{ whole samples}

with :math:`\sigma` = ``noise_std``, :math:`f_c` = ``filter_cutoff``, :math:`h_k` the
step that ends at sample :math:`k`, :math:`\beta` = ``bias``, :math:`F_{fs}` =
``full_scale``, :math:`q` = ``resolution`` and :math:`d` = ``delay_samples``
(:class:`~ehsfmu.models.parameters.LoadCellParameters`). The filter is the exact
discretisation of :math:`\dot y = 2\pi f_c\,(x - y)` with the input over each step
taken as the sample at its end, so a filter of infinite cutoff is no filter and adds no
delay. :math:`\operatorname{rem}` is the IEEE remainder (the quotient rounded to the
nearest integer, ties to even; exact): :math:`r_k` is the multiple of :math:`q` nearest
:math:`c_k`. Before the :math:`d`-th sample the delay line holds the first reading.
A stage whose parameter is zero is skipped, not evaluated with zero, so with every
parameter zero the reading is the force bit for bit (its sign of zero included).

**Noise.** :math:`g_k` is a standard Gaussian that is a function of the seed
:math:`s` and :math:`k` alone (a counter-based generator: a restored state, another
edition or another host draws the same numbers). With splitmix64's finalizer
:math:`\mu` (the bijection of 64-bit words of :func:`splitmix64`) and its increment
:math:`\gamma_{64}` = ``0x9E3779B97F4A7C15``, all arithmetic modulo :math:`2^{64}`:

.. math::

    \kappa = \mu(s + \gamma_{64}),\qquad
    z_{k,j} = \mu\big(\kappa + (2k + j + 1)\,\gamma_{64}\big),\quad j = 0, 1,

    u_1 = \big(\lfloor z_{k,0}/2^{11}\rfloor + 1\big)\,2^{-53} \in (0, 1],\qquad
    u_2 = \lfloor z_{k,1}/2^{11}\rfloor\,2^{-53} \in [0, 1),

    g_k = \sqrt{-2\ln u_1}\,\cos(2\pi u_2)

(Box-Muller, the cosine branch). The C twin makes the same integer operations and calls
the same ``sqrt``, ``log`` and ``cos`` of libm, so its numbers are the same bit for bit.
"""
from __future__ import annotations

import math

from .parameters import LoadCellParameters

__all__ = ["splitmix64", "noise_sample", "LoadCell"]

_MASK = (1 << 64) - 1
#: splitmix64's increment, the golden ratio's 64-bit fraction.
GOLDEN_GAMMA = 0x9E3779B97F4A7C15
#: 2 pi as one double (the C twin writes the same literal).
TWO_PI = 6.283185307179586


def splitmix64(z: int) -> int:
    """splitmix64's finalizer :math:`\\mu`: a bijection of 64-bit words that mixes every bit into every bit."""
    z &= _MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return z ^ (z >> 31)


def noise_key(seed: int) -> int:
    """:math:`\\kappa = \\mu(s + \\gamma_{64})` of the module docstring."""
    return splitmix64(seed + GOLDEN_GAMMA)


def noise_sample(key: int, k: int) -> float:
    """The standard Gaussian :math:`g_k` of sample ``k`` for the key :func:`noise_key` of a seed."""
    z0 = splitmix64(key + (2 * k + 1) * GOLDEN_GAMMA)
    z1 = splitmix64(key + (2 * k + 2) * GOLDEN_GAMMA)
    u1 = ((z0 >> 11) + 1) * 2.0 ** -53
    u2 = (z1 >> 11) * 2.0 ** -53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(TWO_PI * u2)


class LoadCell:
    """The sensor as a sampled model: ``advance(h)`` over a step, then ``sample(F)`` at its end.

    The state is the number of the next sample, the filter's output, the delay line (the
    last ``delay_samples`` readings, oldest first) and the last step; all immutable
    values, so a shallow copy of the attributes is a saved state.
    """

    def __init__(self, params: LoadCellParameters):
        self.params = params
        self.key = noise_key(params.seed)
        self.reset()

    def reset(self) -> None:
        self.count = 0          # k of the next sample
        self.step = 0.0         # h_k: the step that ends at the next sample [s]
        self.filtered = 0.0     # y_{k-1} [N]
        self.delay_line = ()    # r_{k-d} .. r_{k-1} [N]
        self.noise = 0.0        # sigma g_k of the last sample [N]
        self.reading = 0.0      # F_meas of the last sample [N]

    def advance(self, step: float) -> None:
        """One communication step of ``step`` [s] ends at the next sample."""
        self.step = step

    def sample(self, force: float) -> float:
        """The reading :math:`F_{meas,k}` of the force :math:`F_k` at sample :math:`k`; the next is :math:`k+1`."""
        p = self.params
        k = self.count
        x = force
        self.noise = 0.0
        if p.noise_std > 0.0:
            self.noise = p.noise_std * noise_sample(self.key, k)
            x = x + self.noise
        if p.filter_cutoff > 0.0 and k > 0:
            a = math.exp(-TWO_PI * p.filter_cutoff * self.step)
            x = a * self.filtered + (1.0 - a) * x
        self.filtered = x
        if p.bias != 0.0:
            x = x + p.bias
        if p.full_scale > 0.0:
            if x > p.full_scale:
                x = p.full_scale
            elif x < -p.full_scale:
                x = -p.full_scale
        if p.resolution > 0.0:
            x = x - math.remainder(x, p.resolution)
        if p.delay_samples > 0:
            line = self.delay_line if k > 0 else (x,) * p.delay_samples
            self.reading = line[0]
            self.delay_line = line[1:] + (x,)
        else:
            self.reading = x
        self.count = k + 1
        return self.reading
