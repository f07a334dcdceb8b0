"""The figures of merit (issue 21 point 3, drillmc.merit): each on a synthetic signal whose
answer is known exactly, one rule for record and model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillmc import merit
from drillmc.measurement import STUCK_BELOW, low_pass, statistics

DT = 0.001
N = 2000
#: Samples a cycle, and of them stuck: 400 ms cycles, stuck 100 ms of each.
CYCLE, STUCK = 400, 100


def phase() -> np.ndarray:
    """Each sample's place in its cycle (0 .. CYCLE-1); the record starts mid-slip, so five
    stuck spells (at samples 200, 600, ..., 1800) lie wholly inside it."""
    return (np.arange(N) + 200) % CYCLE


def stick_slip(peak: float = 20.0) -> np.ndarray:
    """Bit speed: exactly 0 while stuck, at least 1 rad/s in slip (a half sine up to
    ``peak``, reached at the slip's middle sample)."""
    ph = phase()
    slip = 1.0 + (peak - 1.0) * np.sin(np.pi * (ph - STUCK) / (CYCLE - STUCK))
    return np.where(ph < STUCK, 0.0, slip)


def test_stuck_fraction_period_and_peak():
    w = stick_slip()
    got = merit.figures(w, np.ones(N), DT, filtered=True)
    assert got.stuck_fraction == 0.25  # 5 spells x 100 of 2000 samples
    assert got.stick_slip_period == pytest.approx(CYCLE * DT, rel=1e-12)
    assert got.peak_speed == 20.0


def test_the_stuck_rule_is_the_calibration_window_s():
    w = stick_slip()
    w[w == 0.0] = STUCK_BELOW - 1e-9  # just below the threshold: still stuck
    assert merit.figures(w, np.ones(N), DT, filtered=True).stuck_fraction == 0.25
    assert statistics(w, DT, filtered=True).stuck_fraction == 0.25
    w[w < STUCK_BELOW] = STUCK_BELOW  # at it: turning
    assert merit.figures(w, np.ones(N), DT, filtered=True).stuck_fraction == 0.0


def test_torque_swing_is_the_range():
    T = 0.8 + 2.4 * phase() / (CYCLE - 1)  # a sawtooth from 0.8 to 3.2 N m
    assert merit.figures(stick_slip(), T, DT, filtered=True).torque_swing == pytest.approx(
        2.4, abs=1e-12
    )


def test_the_torque_change_during_stuck_spells():
    ph = phase()
    T = np.where(ph < STUCK, 3.0 - 0.007 * ph, 1.0)  # falls by 0.007 N m a sample while stuck
    got = merit.figures(stick_slip(), T, DT, filtered=True)
    assert got.stuck_torque_change == pytest.approx(-0.007 * (STUCK - 1), abs=1e-12)
    assert len(merit.stuck_spells(stick_slip())) == 5


def test_a_spell_cut_by_the_window_is_left_out():
    w, T = stick_slip()[250:], np.arange(N - 250, dtype=float)  # rising by 1 a sample
    w[:50] = 0.0  # a spell at the start: its beginning unseen
    spells = merit.stuck_spells(w)
    assert len(spells) == 4 and spells[0][0] > 50
    assert merit.stuck_torque_change(w, T) == pytest.approx(STUCK - 1)


def test_the_cycle_width_is_the_accelerating_minus_the_decelerating_branch():
    ph = np.arange(N) % CYCLE
    rising = ph < CYCLE // 2
    w = np.where(rising, 0.1 * ph, 20.0 - 0.1 * (ph - CYCLE // 2))  # a triangle, 0 to 20 rad/s
    T = 1.0 + 0.05 * w + np.where(rising, 0.3, -0.3)
    assert merit.cycle_width(w, T, DT) == pytest.approx(0.6, abs=1e-12)
    assert merit.cycle_width(w, 2.0 - (T - 2.0), DT) == pytest.approx(-0.6, abs=1e-12)


def test_figures_undefined_on_a_signal_without_them_are_nan():
    w = np.full(N, 2.0)  # turning slowly, never stuck, never in 5-15 rad/s
    got = merit.figures(w, np.ones(N), DT, filtered=True)
    assert got.stuck_fraction == 0.0
    assert all(
        math.isnan(v) for v in (got.stick_slip_period, got.cycle_width, got.stuck_torque_change)
    )


def test_one_rule_for_record_and_model_the_10_hz_low_pass():
    rng = np.random.default_rng(0)
    w = stick_slip() + 0.5 * rng.standard_normal(N)
    T = 2.0 + 0.1 * stick_slip() + 0.05 * rng.standard_normal(N)
    raw = merit.figures(w, T, DT)
    assert raw == merit.figures(low_pass(w, DT), low_pass(T, DT), DT, filtered=True)
    assert raw.stuck_fraction == statistics(w, DT).stuck_fraction
    assert list(raw.as_dict()) == list(merit.FIGURES)
