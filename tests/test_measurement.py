"""Measured records: reading the rig's data in SI units, and the statistics a calibration
compares (issue 14's data side)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from drillmc.errors import ConfigError
from drillmc.measurement import (
    RIG_COLUMNS,
    STUCK_BELOW,
    low_pass,
    read_measurement,
    statistics,
)

FIXTURE = Path(__file__).parent / "data" / "rig_175_window.csv"
RIG = Path(__file__).parent / "data" / "175_completo_1.mat"
#: The record as published (tests/data/README.md).
RIG_SHA256 = "e53a83624931cede768af54f1d6b0388b6069a37298aa35f60158ef4317284a1"


@pytest.fixture(scope="module")
def rig():
    return read_measurement(FIXTURE)


def test_the_excerpt_is_the_rig_s_window_in_si_units(rig):
    assert rig.time[0] == pytest.approx(36.5) and rig.time[-1] == pytest.approx(41.5)
    assert rig.dt == pytest.approx(1e-3)
    window = rig.window(37.0, 41.0)
    # the figures the calibration issue quotes for 37-41 s
    assert window.top_speed.mean() == pytest.approx(8.69, abs=0.01)
    assert window.top_speed.std() == pytest.approx(3.55, abs=0.01)
    assert window.torque_on_bit.min() == pytest.approx(0.46, abs=0.005)
    assert window.torque_on_bit.max() == pytest.approx(3.27, abs=0.005)


def test_the_rig_s_stick_slip_by_the_one_rule(rig):
    w = low_pass(rig.bit_speed, rig.dt)
    keep = (rig.time >= 37.0) & (rig.time <= 41.0)
    s = statistics(w[keep], rig.dt, filtered=True)
    assert 0.08 < s.stuck_fraction < 0.11  # "below 0.3 rad/s about 9 % of that window"
    assert s.stick_slip_period == pytest.approx(0.37, rel=0.05)  # "about every 0.37 s"
    assert s.peak_speed == pytest.approx(20.0, rel=0.05)  # "about 20 rad/s"
    assert s.n_stick == 11


def test_statistics_of_a_known_signal():
    dt = 1e-3
    t = np.arange(0, 4, dt)
    # stuck for the first 0.1 s of every 0.5 s, 10 rad/s otherwise
    w = np.where((t % 0.5) < 0.1, 0.0, 10.0)
    s = statistics(w, dt, filtered=True)
    assert s.stuck_fraction == pytest.approx(0.2, abs=1e-3)
    assert s.stick_slip_period == pytest.approx(0.5, abs=1e-9)
    assert s.n_stick == 7 and s.peak_speed == 10.0  # the first spell starts at t = 0
    assert math.isnan(statistics(np.full(100, 5.0), dt, filtered=True).stick_slip_period)
    assert STUCK_BELOW == 0.3


def test_low_pass_keeps_slow_signals_and_removes_fast_ones():
    dt = 1e-3
    t = np.arange(0, 10, dt)
    slow, fast = np.sin(2 * np.pi * 1.0 * t), np.sin(2 * np.pi * 100.0 * t)
    out = low_pass(slow + fast, dt)
    inner = slice(1000, -1000)
    assert np.abs(out[inner] - slow[inner]).max() < 0.01


def test_the_full_record_in_the_repository_is_the_published_one():
    import hashlib

    assert hashlib.sha256(RIG.read_bytes()).hexdigest() == RIG_SHA256


def test_the_full_mat_record_reads_as_the_fixture(rig):
    full = read_measurement(RIG, columns=RIG_COLUMNS, speed_unit="rpm").window(36.5, 41.5)
    assert np.allclose(full.bit_speed, rig.bit_speed, rtol=1e-9, atol=1e-9)
    assert np.allclose(full.top_speed, rig.top_speed, rtol=1e-9, atol=1e-9)
    assert np.array_equal(full.torque_on_bit, rig.torque_on_bit)


@pytest.mark.parametrize(
    ("text", "kwargs", "words"),
    [
        ("time,top_speed,bit_speed\n0,1,2\n1,1,2\n2,1,2\n", {}, "no variable 'torque_on_bit'"),
        ("time,top_speed,bit_speed,torque_on_bit\n0,1,2,3\n2,1,2,3\n3,1,2,3\n", {}, "uniform"),
        ("time,top_speed,bit_speed,torque_on_bit\n0,1,2,3\n1,1,x,3\n2,1,2,3\n", {}, "line 3"),
        ("time,top_speed,bit_speed,torque_on_bit\n0,1,2,3\n", {}, "at least 3"),
        ("time,a,b,c\n0,1,2,3\n1,1,2,3\n2,1,2,3\n", {"columns": {"speed": "a"}}, "not a signal"),
        (
            "time,top_speed,bit_speed,torque_on_bit\n0,1,2,3\n1,1,2,3\n2,1,2,3\n",
            {"speed_unit": "deg/s"},
            "rad/s, rpm",
        ),
    ],
)
def test_bad_records_are_refused_saying_why(text, kwargs, words, tmp_path):
    path = tmp_path / "record.csv"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        read_measurement(path, **kwargs)
    assert words in str(err.value)


def test_a_window_outside_the_record_is_refused(rig):
    with pytest.raises(ConfigError, match="not inside"):
        rig.window(30.0, 38.0)
    with pytest.raises(ConfigError, match="empty"):
        rig.window(39.0, 38.0)


@pytest.mark.parametrize(
    ("t0", "t1", "words"),
    [
        (math.nan, 39.0, "T0 = nan is not a number"),
        (37.0, math.nan, "T1 = nan is not a number"),
        (37.0, math.inf, "T1 = inf is not a finite time"),
        (-math.inf, 39.0, "T0 = -inf is not a finite time"),
    ],
)
def test_a_window_time_that_is_no_number_is_named(rig, t0, t1, words):
    with pytest.raises(ConfigError, match=words):  # not "empty", not "not inside"
        rig.window(t0, t1)


def test_a_file_that_is_not_matlab_is_refused(tmp_path):
    path = tmp_path / "x.mat"
    path.write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(ConfigError, match="not a readable MATLAB file"):
        read_measurement(path)
