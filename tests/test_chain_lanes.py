"""The chain kernel's fast path (issue 31): samples as SIMD lanes, each nominal step one RK4 step
across a group, kept where no event falls in it (drillmc.kernel.chain_lanes). A run of fewer
samples than a group takes the exact path's entry (drillmc.kernel.chain_run.chain_entry), so
every run here has at least a group.

The fast path computes what the exact path computes, in the same order of operations, so every
output and summary must be the same bit for bit with it on and off (``vector=False``: every step
through the exact path), whatever the group a sample falls in or the thread count; and it must
take the steps it can (else the first property would hold trivially).
"""

from __future__ import annotations

from pathlib import Path

import numba
import numpy as np
import pytest

import drillmc
from drillmc.kernel import blocks
from drillmc.kernel.bookkeeping import numerics
from drillmc.kernel.chain import CHAIN_LANES
from drillmc.kernel.chain_run import integrate_chain
from drillmc.kernel.driver import drive_table

ROOT = Path(__file__).resolve().parents[1]
NL4 = ROOT / "configs" / "navarro_lopez_4dof.toml"
#: The benchmark's bit sticks about every 17 s; its static torque random, each sample its own.
RANDOM = [
    "parameters.T_sb1={distribution='uniform', support=[11500.0, 12700.0]}",
    "output.dtype='float64'",
]


def _config(path, n, overrides):
    return drillmc.load_config(path, samples=n, overrides=overrides)


def _same(a: blocks.Integration, b: blocks.Integration) -> None:
    assert a.outputs.keys() == b.outputs.keys()
    for name in a.outputs:
        assert np.array_equal(a.outputs[name], b.outputs[name], equal_nan=True), name
    assert np.array_equal(a.summary, b.summary, equal_nan=True)


CASES = {
    # sticks and breaks away, the rock's step at t1 = 50 s inside the run; two groups
    "4-DOF benchmark, sticking": (NL4, CHAIN_LANES + 6, [*RANDOM, "simulation.t_end=60.0"]),
    # refined near zero speed (the exact path's sub-steps), a step of 5 ms, output every 10 ms
    "4-DOF benchmark, refined": (
        NL4,
        CHAIN_LANES,
        [*RANDOM, "simulation.t_end=40.0", "simulation.refine=4", "simulation.dt=0.005"],
    ),
    # 24 inertias, a linear ramp of the rock from 5 to 15 s (its breakpoints, a fresh profile)
    "field string, ramp": (
        ROOT / "configs" / "field_string.toml",
        CHAIN_LANES,
        [
            "simulation.t_end=20.0",
            "parameters.t1=5.0",
            "parameters.t2=15.0",
            "output.dtype='float64'",
        ],
    ),  # fmt: skip
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_fast_path_gives_the_exact_paths_results_bit_for_bit(case):
    path, n, overrides = CASES[case]
    config = _config(path, n, overrides)
    P = drillmc.parameter_matrix(config)
    _same(blocks.integrate(config, P), blocks.integrate(config, P, vector=False))


def test_a_set_speed_from_a_record_fast_and_exact_agree(tmp_path):
    """A measured drive: its knots end steps, every lane's profile is fresh each step."""
    t = np.arange(0.0, 30.01, 0.25)
    record = tmp_path / "set.csv"
    np.savetxt(record, np.c_[t, 5.0 + 1.5 * np.sin(2 * np.pi * t / 10.0)], delimiter=",",
               header="time,top_speed", comments="")  # fmt: skip
    config = _config(
        NL4, CHAIN_LANES, [*RANDOM, f"drive.top_speed={record}", "simulation.t_end=30.0"]
    )
    P = drillmc.parameter_matrix(config)
    _same(blocks.integrate(config, P), blocks.integrate(config, P, vector=False))


def test_one_inertia_under_a_speed_top_fast_and_exact_agree():
    """N = 1: the string's torque on the bit reads the top's speed (the lanes' own branch)."""
    config = _config(
        None,
        CHAIN_LANES,
        [
            "string.J=[0.0318]",
            "string.k=[0.073]",
            "string.c=[1e-4]",
            "bit.law='stribeck'",
            "bit.w_s=1.5",
            "bit.delta=2.0",
            "simulation.dt=0.005",
            "simulation.t_end=30.0",
            "parameters.t1=10.0",
            "parameters.t2=20.0",
            "transition.shape='linear'",
            "parameters.T_cb1=3.0",
            "parameters.T_cb2=5.0",
            "parameters.T_sb1={distribution='uniform', support=[5.0, 7.0]}",
            "parameters.T_sb2=8.0",
            "top.speed=10.0",
            "output.dtype='float64'",
        ],
    )
    P = drillmc.parameter_matrix(config)
    fast = blocks.integrate(config, P)
    assert (fast.outputs["bit_speed"] == 0.0).any()  # it sticks: the stuck lanes' residuals
    _same(fast, blocks.integrate(config, P, vector=False))


def test_a_sample_is_the_same_whatever_its_group_and_the_thread_count():
    config = _config(NL4, CHAIN_LANES + 6, [*RANDOM, "simulation.t_end=30.0"])
    P = drillmc.parameter_matrix(config)
    whole = blocks.integrate(config, P)
    for j in (0, CHAIN_LANES - 1, CHAIN_LANES + 3):  # first and last lanes, whatever the groups
        alone = blocks.integrate(config.replace(n_samples=1), P[j : j + 1])
        for name, value in alone.outputs.items():
            assert np.array_equal(value[0], whole.outputs[name][j], equal_nan=True), (j, name)
        assert np.array_equal(alone.summary[0], whole.summary[j], equal_nan=True)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        one = blocks.integrate(config, P)
    finally:
        numba.set_num_threads(threads)
    _same(one, whole)


def test_the_fast_path_takes_every_step_but_the_events():
    """Steps with no event go through the lanes: of the benchmark's 3000 steps, the exact path
    takes the ones where the bit sticks or breaks away and the rock's step (each sample a few
    dozen); with the fast path off it takes every one."""
    config = _config(NL4, CHAIN_LANES, [*RANDOM, "simulation.t_end=30.0"])
    P = drillmc.parameter_matrix(config)
    steps = round(config.t_end / config.dt)
    args = (config.model, P)
    fast = integrate_chain(*args, numerics(config, "float64"), drive_table(config))
    exact = integrate_chain(*args, numerics(config, "float64", vector=False), drive_table(config))
    assert np.all(exact["exact_steps"] == steps)
    assert np.all(fast["exact_steps"] >= 1)  # each sample breaks away from rest at least
    assert np.all(fast["exact_steps"] < 0.02 * steps), fast["exact_steps"]
    for name in ("bit_speed", "torque_on_bit", "motor_torque", "summary"):
        assert np.array_equal(fast[name], exact[name], equal_nan=True), name


#: Tops with modes under a torque limit that clips (and holds) on the benchmark: the lanes settle
#: no mode and take no step where a switch fires (tests/test_pi_limit.py, test_controllers.py).
LIMITED = {
    "pi": ({"Omega": 5.0, "k_p": 20000.0, "k_i": 5000.0, "T_max": 9000.0}, 0.01),
    "z_torque": (
        {
            "Omega": 5.0,
            "k_p": 1393.0,
            "k_i": 500.0,
            "g": 0.25,
            "zeta": 1393.0,
            "tau_hp": 3.2,
            "tau_lp": 8e-4,
            "T_max": 14000.0,
        },
        0.002,
    ),  # fmt: skip
    # the string's torque rate in its held mode's decisions (Modes.string_rate)
    "soft_speed": (
        {"Omega": 5.0, "k_p": 20000.0, "k_i": 5000.0, "J_c": 500.0, "T_max": 15000.0},
        0.01,
    ),
}


@pytest.mark.parametrize("kind", sorted(LIMITED))
def test_a_limited_top_fast_and_exact_agree_through_its_clips(kind):
    from test_chain_kernel import NL4 as VALUES  # noqa: PLC0415
    from test_chain_kernel import _values  # noqa: PLC0415

    from drillmc.kernel.bookkeeping import numerics_for  # noqa: PLC0415
    from drillmc.laws import LAWS  # noqa: PLC0415
    from drillmc.models.chain import Chain  # noqa: PLC0415
    from drillmc.tops import TOPS  # noqa: PLC0415

    values, dt = LIMITED[kind]
    model = Chain(n=3, law=LAWS["karnopp_exp"], top=TOPS[kind])
    P = np.repeat(_values(model, VALUES | values), CHAIN_LANES, axis=0)
    P[:, model.index["T_sb1"]] *= np.linspace(0.97, 1.03, CHAIN_LANES)  # each lane its events
    out = {}
    for vector in (True, False):
        run = numerics_for(model, dt=dt, output_dt=0.01, t_end=20.0, step_at="t1", refine=1,
                           vector=vector)  # fmt: skip  # no refined steps: the exact path's
        out[vector] = integrate_chain(model, P, run)
    limit = values["T_max"]
    assert (np.abs(out[True]["motor_torque"]) == limit).any()  # it clips
    # the exact path takes the steps where the bit or the top switches, the lanes the rest
    assert (out[True]["exact_steps"] < 0.02 * round(20.0 / dt)).all(), out[True]["exact_steps"]
    for name in ("bit_speed", "torque_on_bit", "motor_torque", "string_torque", "summary"):
        assert np.array_equal(out[True][name], out[False][name], equal_nan=True), name


def test_a_small_run_takes_the_exact_paths_entry_and_a_group_the_lanes():
    from drillmc.kernel.chain import simulate_chain, simulate_chain_exact  # noqa: PLC0415
    from drillmc.kernel.chain_run import chain_entry  # noqa: PLC0415

    config = _config(NL4, 1, RANDOM)
    run = numerics(config, "float64")
    assert chain_entry(run, CHAIN_LANES - 1) is simulate_chain_exact
    assert chain_entry(run, CHAIN_LANES) is simulate_chain
    assert chain_entry(run._replace(vector=False), 10 * CHAIN_LANES) is simulate_chain_exact


def test_groups_share_the_samples_out_evenly_among_the_threads():
    from drillmc.kernel.chain_run import group_size

    assert group_size(195, 1) == CHAIN_LANES  # one thread: full groups, the tail's last
    assert group_size(195, 2) == 49  # four groups of 49 (48), not 64, 64, 64 and 3
    for threads in (1, 2, 3, 4, 8):
        for n in range(CHAIN_LANES, 700):
            size = group_size(n, threads)
            groups = -(-n // size)
            assert size <= CHAIN_LANES and (groups - 1) * size < n  # no group empty
            per_thread = [0] * threads  # numba's static split: consecutive, as many each
            for g in range(groups):
                per_thread[g * threads // groups] += min(size, n - g * size)
            assert max(per_thread) - min(per_thread) <= size, (n, threads)


@pytest.mark.parametrize("n", [3, CHAIN_LANES], ids=["exact path's entry", "lanes' entry"])
def test_both_output_dtypes_are_one_specialisation_of_each_entry(n):
    """A run stored as float32 and one in float64 (a calibration's, ``integrate``'s) pass the
    entry arguments of one type, so they share its compile; the float32 outputs are the float64
    ones rounded (the kernel works in float64 either way), the summaries the same."""
    from drillmc.kernel.chain_run import OUTPUTS, chain_entry, chain_outputs  # noqa: PLC0415

    config = _config(NL4, n, [*RANDOM, "simulation.t_end=2.0", "output.speeds='all'"])
    P, drive = drillmc.parameter_matrix(config), drive_table(config)
    entry = chain_entry(numerics(config, "float64"), n)
    wide = integrate_chain(config.model, P, numerics(config, "float64"), drive)
    compiled = len(entry.signatures)
    narrow = integrate_chain(config.model, P, numerics(config, "float32"), drive)
    assert len(entry.signatures) == compiled  # nothing compiled for float32
    arguments = [
        numba.typeof(chain_outputs(numerics(config, dtype), {k: out[k] for k in OUTPUTS}))
        for dtype, out in (("float64", wide), ("float32", narrow))
    ]
    assert arguments[0] == arguments[1]
    for name in OUTPUTS:
        assert narrow[name].dtype == np.float32, name
        assert np.array_equal(narrow[name], wide[name].astype(np.float32)), name
    assert np.array_equal(narrow["summary"], wide["summary"], equal_nan=True)
