"""Sensors (issue 28 points 1 and 3): what a record's channels report of the model, each part
declared once (:mod:`drillmc.sensors`), the instruments against an independent integration,
the ``[sensors]`` table's refusals, a calibration that fits a lag and stores the channels as
the sensors report them, and a cost that sees the stuck spells."""

from __future__ import annotations

import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import drillmc
from drillmc import calibration as cal
from drillmc import sensors
from drillmc.cli import main
from drillmc.config import config_from_dict, load_config
from drillmc.errors import ConfigError
from drillmc.measurement import Measurement, read_measurement

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "tests" / "data" / "rig_175_window.csv"
CONFIGS = ROOT / "configs"
DT = 1e-3


def _signal() -> tuple[np.ndarray, np.ndarray]:
    """A test input on a 1 ms grid over 0.5 s: a step, a ramp and a 30 Hz wave."""
    t = np.arange(0.0, 0.5 + DT / 2, DT)
    x = (
        0.7
        + np.where(t > 0.1, 1.0, 0.0)
        + 3.0 * np.clip(t - 0.25, 0.0, None)
        + 0.4 * np.sin(2 * np.pi * 30.0 * t)
    )
    return t, x


def _integrated(rhs, t: np.ndarray, x: np.ndarray, y0: list[float]) -> np.ndarray:
    """The instrument's ODE integrated by scipy (tight tolerances) with the input linear
    between samples, as the instruments assume; its output at the samples."""
    out = [np.array(y0, float)]
    for n in range(len(t) - 1):
        x0, x1 = x[n], x[n + 1]

        def u(s, x0=x0, x1=x1, t0=t[n]):
            return x0 + (x1 - x0) * (s - t0) / DT

        sol = solve_ivp(
            lambda s, y: rhs(y, u(s)),
            (t[n], t[n + 1]),
            out[-1],
            method="DOP853",
            rtol=1e-12,
            atol=1e-13,
        )
        out.append(sol.y[:, -1])
    return np.array(out)[:, 0]


@pytest.mark.parametrize("tau", [0.002, 0.02, 0.15])
def test_the_lag_is_the_first_order_ode_solved_exactly(tau):
    t, x = _signal()
    y = sensors.INSTRUMENTS["lag"].respond(x[None], DT, {"tau": np.array([tau])})[0]
    reference = _integrated(lambda y, u: [(u - y[0]) / tau], t, x, [x[0]])
    assert y[0] == pytest.approx(x[0], abs=1e-14)  # started with the output equal to the input
    assert np.max(np.abs(y - reference)) < 1e-9


@pytest.mark.parametrize(("f", "zeta"), [(20.0, 0.3), (80.0, 1.0 / np.sqrt(2.0))])
def test_the_second_order_low_pass_is_its_ode_solved_exactly(f, zeta):
    t, x = _signal()
    wc = 2 * np.pi * f
    y = sensors.INSTRUMENTS["second_order"].respond(
        x[None], DT, {"f": np.array([f]), "zeta": np.array([zeta])}
    )[0]
    reference = _integrated(
        lambda y, u: [y[1], wc * wc * (u - y[0]) - 2 * zeta * wc * y[1]], t, x, [x[0], 0.0]
    )
    assert y[0] == pytest.approx(x[0], abs=1e-12)
    assert np.max(np.abs(y - reference)) < 1e-8


def test_each_row_has_its_own_lag_and_a_zero_lag_is_the_identity():
    _, x = _signal()
    rows = np.vstack([x, 2 * x, x])
    taus = np.array([0.0, 0.01, 0.01])
    y = sensors.INSTRUMENTS["lag"].respond(rows, DT, {"tau": taus})
    assert np.array_equal(y[0], x)
    single = sensors.INSTRUMENTS["lag"].respond(x[None], DT, {"tau": np.array([0.01])})[0]
    assert np.allclose(y[1], 2 * single, rtol=1e-13, atol=1e-13) and np.array_equal(y[2], single)


def test_the_filters_start_in_scipys_steady_state_bit_for_bit():
    """``steady_states`` stacks what ``scipy.signal.lfilter_zi`` solves filter by filter: every
    instrument's filters (a lag of its own each row, the identity, second-order low-passes),
    unnormalised ones, and numerators and denominators of other lengths."""
    from scipy.signal import butter, lfilter_zi  # noqa: PLC0415

    from drillmc.sensors.base import steady_states  # noqa: PLC0415
    from drillmc.sensors.lag import coefficients as lag  # noqa: PLC0415
    from drillmc.sensors.second_order import coefficients as low_pass  # noqa: PLC0415

    rng = np.random.default_rng(3)
    filters = [lag(float(tau), DT) for tau in rng.uniform(0.0, 0.05, 40)] + [lag(0.0, DT)]
    pairs = zip(rng.uniform(5.0, 200.0, 10), rng.uniform(0.2, 1.5, 10), strict=True)
    filters += [low_pass(float(f), float(z), DT) for f, z in pairs]
    filters += [butter(4, 0.1), butter(5, 0.25), (np.array([2.0, 1.0]), np.array([2.0, -0.5])),
                (np.array([0.3]), np.array([1.0, -0.7])), (np.array([1.0, 0.5, 0.2]),
                np.array([4.0, -1.0]))]  # fmt: skip
    for (b, a), zi in zip(filters, steady_states(filters), strict=True):
        assert np.array_equal(zi, lfilter_zi(b, a)), (b, a)


def test_every_part_is_declared_once_with_units():
    """The readings and instruments are the registries' (a module each); every channel
    parameter has units, and its name is its instrument's parameter and the channel's."""
    assert set(sensors.READINGS) == {"string", "bit"}
    assert {"none", "lag", "second_order"} <= set(sensors.INSTRUMENTS)
    lag = sensors.INSTRUMENTS["lag"]
    assert [p.name for p in lag.channel_parameters()] == ["tau_torque", "tau_speed"]
    for instrument in sensors.INSTRUMENTS.values():
        assert set(instrument.bounds) == {p.name for p in instrument.parameters}
        for p in instrument.channel_parameters():
            assert p.units and p.long_name


def test_a_configuration_keeps_its_sensors_through_its_toml():
    raw = load_config(CONFIGS / "rig_2dof.toml").to_dict()
    raw["sensors"] = {"torque": "bit", "instrument": "lag", "tau_torque": 0.02}
    config = config_from_dict(raw)
    again = config_from_dict(tomllib.loads(config.to_toml()))
    assert again.sensors == config.sensors
    assert again.sensors.values == {"tau_torque": 0.02, "tau_speed": 0.0}
    assert "sensors" not in load_config(CONFIGS / "rig_2dof.toml").to_dict()  # the default


@pytest.mark.parametrize(
    ("table", "key", "words"),
    [
        ({"torque": "motor"}, "sensors.torque", "'string', 'bit'"),
        ({"instrument": "kalman"}, "sensors.instrument", "'lag'"),
        ({"tau_torque": 0.01}, "sensors.tau_torque", 'set sensors.instrument = "lag"'),
        ({"instrument": "lag", "tau_torque": -0.01}, "sensors.tau_torque", ">= 0"),
        ({"instrument": "lag", "tau_torque": "fast"}, "sensors.tau_torque", "finite number"),
        ({"instrument": "lag", "tau_torque": float("inf")}, "sensors.tau_torque", "finite"),
        (
            {"instrument": "lag", "gain": 2.0},
            "sensors.gain",
            "allowed: torque, instrument, tau_torque, tau_speed",
        ),
        ({"instrument": "second_order", "f_torque": 0.0}, "sensors.f_torque", "> 0"),
    ],
)
def test_a_bad_sensors_table_is_refused_by_its_key(table, key, words):
    with pytest.raises(ConfigError) as caught:
        sensors.from_table(table)
    assert caught.value.key == key and words in caught.value.message


def test_a_bad_sensors_setting_is_one_line_and_exit_2(tmp_path, capsys):
    out, model = tmp_path / "fit.h5", tmp_path / "model.toml"
    model.write_text((CONFIGS / "rig_1dof.toml").read_text() + '\n[sensors]\ntorque = "motor"\n')
    code = main(
        ["calibrate", str(RIG), "-o", str(out), "--window", "37", "38", "--model", str(model)]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "sensors.torque" in err and not out.exists()


def test_a_grid_axis_on_a_sensor_is_refused(tmp_path, capsys):
    code = main(
        [
            "sweep",
            str(CONFIGS / "paper_step.toml"),
            "-o",
            str(tmp_path / "m.h5"),
            "--grid",
            "sensors.tau_torque=0.01:0.02:2",
            "--samples",
            "2",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "sensors.tau_torque cannot be swept" in err
    assert not (tmp_path / "m.h5").exists()


@pytest.fixture(scope="module")
def lagged_fit(tmp_path_factory):
    """A tiny fit of the 2-inertia Stribeck model with the torque read on the bit through a
    fitted lag, validated on a later window."""
    where = tmp_path_factory.mktemp("sensors")
    model = where / "model.toml"
    raw = load_config(CONFIGS / "rig_2dof_stribeck.toml").to_dict()
    raw["sensors"] = {"torque": "bit", "instrument": "lag", "tau_torque": 0.02}
    model.write_text(config_from_dict(raw).to_toml())
    out = where / "fit.h5"
    mp = pytest.MonkeyPatch()
    mp.setattr(cal, "GENERATIONS", 2)
    mp.setattr(cal, "POLISH_ITERATIONS", 2)
    try:
        assert (
            main(
                [
                    "calibrate",
                    str(RIG),
                    "-o",
                    str(out),
                    "--window",
                    "37",
                    "38",
                    "--validate",
                    "38",
                    "39",
                    "--model",
                    str(model),
                    "--fit",
                    "k_2,T_sb1,tau_torque",
                    "--quiet",
                ]
            )
            == 0
        )
    finally:
        mp.undo()
    return out, model


def test_a_fit_stores_the_channels_as_the_sensors_report_them(lagged_fit):
    out, model = lagged_fit
    with h5py.File(out) as f:
        attrs = dict(f.attrs)
        tau = float(f["best/tau_torque"][()])
        assert f["best/tau_torque"].attrs["units"] == "s"
        fit = {
            n: f[f"fit/{n}"][:]
            for n in ("torque_on_bit", "friction_torque", "string_torque", "bit_speed")
        }
        validated = f["validate/fit/torque_on_bit"][:]
        assert "through a" in f["fit/torque_on_bit"].attrs["long_name"]
    assert 1e-4 <= tau <= 0.2
    assert "torque: bit" in attrs["sensors"] and f"tau_torque = {tau:.6g} s" in attrs["sensors"]
    assert "torque on the bit" in attrs["measured_torque"]
    # the fitted configuration holds the sensors at the fitted lag
    config = drillmc.config_from_dict(tomllib.loads(attrs["config"]))
    assert config.sensors.torque.name == "bit" and config.sensors.values["tau_torque"] == tau
    # /fit/torque_on_bit is the friction torque through the lag, from the run's start: the
    # window's part of the whole run's reading differs from a lag started at the window
    # (the fit's run starts before it), so rerun the problem and compare like for like
    prob = cal.problem(
        read_measurement(RIG),
        (37.0, 38.0),
        ("k_2", "T_sb1", "tau_torque"),
        base=load_config(model),
    )
    x = np.array(
        [
            [
                np.log(v) if cal._log_scale(n) else v
                for n, v in ((n, float(h5py.File(out)[f"best/{n}"][()])) for n in prob.names)
            ]
        ]
    )
    sig = cal.signals(prob, x)
    keep = prob.in_window
    lagged = sensors.INSTRUMENTS["lag"].respond(
        sig.friction_torque, prob.data.dt, {"tau": np.array([tau])}
    )
    assert np.allclose(fit["torque_on_bit"], lagged[0, keep], rtol=0, atol=1e-12)
    assert np.array_equal(fit["friction_torque"], sig.friction_torque[0, keep])
    assert np.array_equal(fit["bit_speed"], sig.bit_speed[0, keep])  # tau_speed 0: as it is
    assert not np.allclose(fit["torque_on_bit"], fit["friction_torque"])
    assert np.isfinite(validated).all()


def test_info_and_verify_read_a_sensor_fit(lagged_fit, capsys):
    out, _ = lagged_fit
    assert main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    (line,) = [x for x in text.splitlines() if x.startswith("sensors: ")]
    assert "torque: bit" in line and "instrument: lag" in line and "tau_torque" in line
    assert "rest" in text and "hold" in text  # the validation's terms
    assert main(["verify", str(out)]) == 0


def test_a_sensor_parameter_of_no_instrument_cannot_be_fitted(tmp_path, capsys):
    code = main(
        [
            "calibrate",
            str(RIG),
            "-o",
            str(tmp_path / "f.h5"),
            "--window",
            "37",
            "38",
            "--model",
            str(CONFIGS / "rig_1dof.toml"),
            "--fit",
            "k,tau_torque",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "--fit" in err and "'tau_torque' cannot be fitted" in err


def test_the_cost_rises_when_the_stuck_spells_are_smoothed_away():
    """A simulated record that sticks (the paper's 1-DOF model at 0.9.0's rig fit, driven by
    the rig's top speed) against the same signal, and against it with each stuck spell smoothed
    into a dip that never stops: the cost is zero, then its stuck terms and the whole cost
    rise, several times as much as 0.9.0's cost (the speed and the cycle alone) does."""
    base = load_config(CONFIGS / "rig_1dof.toml")  # at 0.9.0's fit
    rig = read_measurement(RIG)
    prob = cal.problem(rig, (37.0, 39.0), base=base)
    values = {n: float(base.parameters[n].centre()) for n in prob.names}
    x = np.array([[cal._to_search(n, np.float64(values[n])) for n in prob.names]])
    w, T = cal.simulate(prob, x)
    assert (w[0][prob.in_window] < 0.3).mean() > 0.1  # it sticks
    # the simulated signal as the record
    data = prob.data
    simulated = Measurement(data.time, data.top_speed, w[0], T[0], source="")
    sim = cal.problem(simulated, (37.0, 39.0), base=base)
    skip = round((sim.data.time[0] - data.time[0]) / data.dt)  # its own last break-away
    w, T = w[:, skip:], T[:, skip:]
    smooth = _smoothed(w[0])[None]  # each spell a dip to 0.5 rad/s and out again
    stuck, left = ((v[0][sim.in_window] < 0.3).mean() for v in (w, smooth))
    assert left < stuck / 3
    same, after = cal.cost_terms(sim, w, T), cal.cost_terms(sim, smooth, T)
    assert same.total[0] == 0.0
    assert after.rest[0] > 0.2 and after.total[0] > 0.03
    old = cal.cost_terms(sim, smooth, T, cal.WEIGHTS_090).total[0]
    assert after.total[0] > 3 * old


def _smoothed(w: np.ndarray, margin: int = 10, floor: float = 0.5) -> np.ndarray:
    """``w`` with each stuck spell (below 0.3 rad/s) and ``margin`` samples either side
    replaced by a V-shaped dip to ``floor``: the bit slows, nearly stops, and leaves at once."""
    out = w.copy()
    stuck = out < 0.3
    change = np.flatnonzero(np.diff(stuck.astype(int)))
    starts = [i + 1 for i in change if stuck[i + 1]] + ([0] if stuck[0] else [])
    ends = [i for i in change if stuck[i]]
    for a in sorted(starts):
        b = next((e for e in ends if e >= a), len(out) - 1)
        lo, hi = max(a - margin, 0), min(b + margin, len(out) - 1)
        mid = (lo + hi) // 2
        out[lo : mid + 1] = np.linspace(out[lo], floor, mid - lo + 1)
        out[mid : hi + 1] = np.linspace(floor, out[hi], hi - mid + 1)
    return out


def test_the_hold_term_sees_the_torque_in_the_stuck_spells():
    """The record against itself with its torque raised where its bit rests, by 0.2 N m times
    the rest's depth: the speed and rest terms stay zero, and the hold term is about the
    raise squared (in units of the torque's deviation), weighted as the term weights."""
    record = read_measurement(RIG)
    prob = cal.problem(record, (37.0, 39.0), base=load_config(CONFIGS / "rig_1dof.toml"))
    w, T = prob.data.bit_speed[None], prob.data.torque_on_bit[None]
    assert cal.cost_terms(prob, w, T).total[0] == 0.0
    r = cal.rest(w, prob.data.dt)
    terms = cal.cost_terms(prob, w, T + 0.2 * r)
    rw = r[0, prob.in_window]
    expected = (0.2 / np.std(prob.torque)) ** 2 * np.mean(rw**3) / np.mean(rw)
    assert terms.speed[0] == 0.0 and terms.rest[0] == 0.0
    assert terms.hold[0] == pytest.approx(expected, rel=0.2)


def test_a_record_sampled_below_twice_the_stick_cut_off_is_scored_at_a_lower_one():
    """A record at 50 Hz (every 20th sample of the rig's excerpt) has no 50 Hz to see the
    spells at: they are seen at 0.8 of its Nyquist frequency, and the cost is finite."""
    rig = read_measurement(RIG)
    every = slice(None, None, 20)
    slow = Measurement(
        rig.time[every],
        rig.top_speed[every],
        rig.bit_speed[every],
        rig.torque_on_bit[every],
        source="slow",
    )
    assert cal.stick_cutoff(slow.dt) == pytest.approx(20.0) and cal.stick_cutoff(1e-3) == 50.0
    prob = cal.problem(slow, (37.0, 41.0))  # the paper's values: stable at the 20 ms step
    w, T = prob.data.bit_speed[None], prob.data.torque_on_bit[None]
    terms = cal.cost_terms(prob, w + 0.5, T)
    assert np.isfinite(terms.total).all() and terms.rest[0] > 0.0


def test_a_sensor_bound_outside_its_scale_is_refused_in_one_line(tmp_path, capsys):
    """``tau`` is searched in log space: a lower bound of 0 is refused, keyed --bounds."""
    model = tmp_path / "model.toml"
    model.write_text((CONFIGS / "rig_1dof.toml").read_text() + '\n[sensors]\ninstrument = "lag"\n')
    out = tmp_path / "f.h5"
    code = main(
        [
            "calibrate",
            str(RIG),
            "-o",
            str(out),
            "--window",
            "37",
            "38",
            "--model",
            str(model),
            "--bounds",
            "tau_torque=0:0.05",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--bounds" in err and "tau_torque" in err
    assert not out.exists()
