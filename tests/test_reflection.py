"""A torsional pulse sent up a long string from geometry returns from the top drive reflected by
``r = (zeta - Z) / (zeta + Z)`` (issue 30 point 4; docs/spec.md section 10).

8 km of 5" pipe at rest under a PI whose set speed is 0, the bit free (the field law with no
weight on bit): the problem is linear. The initial state holds an up-going wave packet at 4 Hz
(``w = c f'``, each spring's twist ``-dz f'``); a node at 2,500 m sees it pass up and then come
back down. The ratio of the two passes' spectra at 4 Hz, less the travel between them, is the
top's reflection coefficient, which the lumped string approaches as its segments shorten (its
own impedance differs from the pipe's by ``O(omega dz / c)``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import drillmc
from drillmc.models.damping import reflection

LENGTH, D, d, G, RHO = 8000.0, 0.127, 0.1086, 79.3e9, 7850.0
ZETA = math.pi * (D**4 - d**4) / 32 * math.sqrt(G * RHO)  # 296.5 N m s/rad
C = math.sqrt(G / RHO)  # the wave speed [m/s]
F0, J, OUTPUT_DT = 4.0, 5.0, 1e-3
W0 = 2 * math.pi * F0
PROBE, CENTRE, WIDTH = 2500.0, 5000.0, 600.0  # [m]


def _raw(n: int, k_p: float, k_i: float) -> dict:
    section = {"name": "pipe", "length": LENGTH, "outer_diameter": D, "inner_diameter": d}
    return {
        "string": {"sections": [section | {"G": G, "rho": RHO, "n": n}]},
        "top": {"kind": "pi", "J": J, "c_r": 0.0, "speed": 0.0, "k_p": k_p, "k_i": k_i},
        "bit": {"law": "field", "a_0": 0.0},
        "parameters": {"c_b": 0.0, "WOB1": 0.0, "WOB2": 0.0, "t1": 100.0, "t2": 100.0},
        "simulation": {"t_end": 4.0, "dt": 5e-4, "output_dt": OUTPUT_DT, "refine": 1}
        | {"n_samples": 1},
        "output": {"dtype": "float64", "speeds": "all"},
    }


def measured_reflection(n: int, k_p: float, k_i: float) -> tuple[complex, complex]:
    """The reflection a pulse measures on a string of ``n`` segments, and the formula's."""
    raw = _raw(n, k_p, k_i)
    dz = LENGTH / n
    nodes = dz * np.arange(1, n + 1)  # each node's depth below the top, the bit's last
    k = W0 / C

    def f(z):  # f' of the wave theta = f(z + c t): a Gaussian packet at F0
        return 1e-3 * np.exp(-0.5 * ((z - CENTRE) / WIDTH) ** 2) * np.cos(k * (z - CENTRE))

    state = np.concatenate([-dz * f(nodes - dz / 2), C * f(nodes), [0.0, 0.0]])
    raw["drive"] = {"initial_state": state.tolist()}
    config = drillmc.config_from_dict(raw)
    speeds = drillmc.integrate(config, drillmc.parameter_matrix(config)).outputs["speed"][0]
    t = np.arange(speeds.shape[1]) * OUTPUT_DT
    probe = int(round(PROBE / dz))  # the node at the probe's depth (row 0 is the top)
    w = speeds[probe]
    up, down = (CENTRE - PROBE) / C, (CENTRE + PROBE) / C  # when each pass is centred there
    half = 2.5 * WIDTH / C
    passes = [np.fft.rfft(np.where(abs(t - when) < half, w, 0.0)) for when in (up, down)]
    freq = np.fft.rfftfreq(t.size, OUTPUT_DT)
    j = int(np.argmin(abs(freq - F0)))
    R = passes[1][j] / passes[0][j] * np.exp(2j * math.pi * freq[j] * (down - up))
    values = {name: float(p.centre()) for name, p in config.parameters.items()}
    r = reflection(config.model, values, np.array([2 * math.pi * freq[j]]), ZETA)[0]
    return complex(R), complex(r)


@pytest.mark.parametrize(
    "k_p, k_i, expected",
    [
        (ZETA, W0**2 * J, 0.0),  # tuned at 4 Hz: the pipe's impedance, no reactance: absorbed
        (ZETA / 3, W0**2 * J, 0.5),  # (zeta - zeta/3) / (zeta + zeta/3)
        (ZETA, 0.3 * W0**2 * J, None),  # a reactance: partly reflected, phase shifted
        (50 * ZETA, 25.0, None),  # stiff: nearly all reflected, inverted
    ],
)
def test_a_pulse_returns_from_the_top_reflected_as_the_formula_says(k_p, k_i, expected):
    coarse, r = measured_reflection(400, k_p, k_i)
    fine, _ = measured_reflection(800, k_p, k_i)
    if expected is not None:
        assert r == pytest.approx(expected, abs=1e-3)
    assert abs(fine - r) < 0.05  # magnitude and phase
    # the lumped string's error, O(omega dz / c), halves with its segments
    assert abs(fine - r) < 0.6 * abs(coarse - r) or abs(fine - r) < 2e-3
