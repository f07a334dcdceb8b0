"""Chain models (issue 20): accuracy against the chain reference and speed,
``python -m benchmarks.chain``.

- Accuracy: the chain kernel against ``kernels/chain.py`` (event-driven, DOP853 at 1e-10) on
  docs/spec.md section 7's 4-DOF benchmark (``configs/navarro_lopez_4dof.toml``: its stiff PI, the
  soft one, the stiff one under a torque limit of 15 and 13 kN m, which clips and holds, a
  constant motor torque) and a 2-inertia string under the Stribeck law, at the
  configurations' steps: the max error of bit speed [rad/s] and torque on bit [N m] where the
  two agree on stick and slip.
- Speed, 4-DOF benchmark, 2 threads: the kernel (samples/s, in process, every output kept),
  its own speeds of light (``benchmarks/chain_speed_of_light.py``: plain RK4 of the same chain,
  one sample at a time and the samples as lanes,
  no events, no output) and their ratio; and end to end (``drillmc run`` of the configuration
  with the samples' static torques random, trajectories written).

``--quick``: the first accuracy case alone and 32 samples for the speed (CI, so that it
cannot rot); the default every case and 512.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

import drillmc
from benchmarks.chain_speed_of_light import lane_speed_of_light, speed_of_light
from drillmc.kernel import blocks
from drillmc.kernel.chain_run import model_columns
from drillmc.sampling import parameter_matrix
from kernels.chain import simulate_chain as reference_chain

ROOT = Path(__file__).resolve().parents[1]
NL4 = ROOT / "configs" / "navarro_lopez_4dof.toml"
ROCK = ("T_cb1", "T_cb2", "T_sb1", "T_sb2", "t1", "t2")
RANDOM = ["parameters.T_sb1={distribution='uniform', support=[11500.0, 12700.0]}"]


def _reference(config, top: dict, law: dict) -> dict:
    """The reference run of ``config``'s first sample (its fixed values)."""
    model, p = config.model, {n: k.centre() for n, k in config.parameters.items()}
    names = model.string_names
    return reference_chain(
        [p[n] for n in names["J"]],
        [p[n] for n in names["k"]],
        [p[n] for n in names["c"]],
        d=[p[n] for n in names["d"]] + [0.0],
        c_b=p["c_b"],
        law=law,
        rock={k: p[k] for k in ROCK} | {"shape": config.shape, "step_at": config.step_at},
        top=top,
        t_end=config.t_end,
        output_dt=config.output_dt,
    )


def accuracy(quick: bool = False) -> list[tuple[str, float, float]]:
    """The max errors of every case against the reference; ``quick``: the first case alone
    (the tests check every case: tests/test_chain_kernel.py, tests/test_pi_limit.py)."""
    karnopp = {"name": "karnopp_exp", "gamma_b": 0.9}
    pi = {"kind": "pi", "J": 930.0, "c_r": 425.0, "speed": 5.0}
    cases = [
        (
            "4-DOF, stiff PI (k_p 20000, k_i 5000)",
            [],
            pi | {"k_p": 20000.0, "k_i": 5000.0},
            karnopp,
        ),
        (
            "4-DOF, soft PI (k_p 500, k_i 100)",
            ["top.k_p=500", "top.k_i=100"],
            pi | {"k_p": 500.0, "k_i": 100.0},
            karnopp,
        ),
        *(
            (
                f"4-DOF, stiff PI, torque limit {limit / 1000:g} kN m",
                [f"top.limit={limit}"],
                pi | {"k_p": 20000.0, "k_i": 5000.0, "limit": limit},
                karnopp,
            )
            for limit in (15000.0, 13000.0)
        ),
        (
            "4-DOF, constant torque 11.5 kN m",
            None,
            {"kind": "torque", "J": 930.0, "c_r": 425.0, "torque": 11500.0},
            karnopp,
        ),
    ]
    rows = []
    for label, overrides, top, law in cases[:1] if quick else cases:
        if overrides is None:  # another kind of top: the benchmark's [top] table replaced
            raw = tomllib.loads(NL4.read_text())
            raw["top"] = dict(top)
            raw["output"]["dtype"] = "float64"
            config = drillmc.config_from_dict(raw)
        else:
            config = drillmc.load_config(NL4, overrides=[*overrides, "output.dtype='float64'"])
        rows.append((label, *_errors(config, _reference(config, top, law))))
    if quick:
        return rows
    two = [
        "string.J=[0.02, 0.0318]",
        "string.k=[0.2, 0.073]",
        "string.c=[1e-3, 1e-4]",
        "string.d=[0.002]",
        "bit.law='stribeck'",
        "bit.w_s=1.5",
        "bit.delta=2.0",
        "simulation.dt=0.005",
        "simulation.t_end=40.0",
        "parameters.t1=20.0",
        "parameters.t2=30.0",
        "transition.shape='linear'",
        "output.dtype='float64'",
        "parameters.T_cb1=3.0",
        "parameters.T_cb2=5.0",
        "parameters.T_sb1=6.0",
        "parameters.T_sb2=8.0",
        "top.speed=10.0",
    ]
    config = drillmc.load_config(None, overrides=two, samples=1)
    ref = _reference(
        config, {"kind": "speed", "Omega": 10.0}, {"name": "stribeck", "w_s": 1.5, "delta": 2.0}
    )
    rows.append(("2 inertias, Stribeck (delta 2), re-sticking", *_errors(config, ref)))
    return rows


def _errors(config, ref) -> tuple[float, float]:
    outputs = blocks.integrate(config, parameter_matrix(config.replace(n_samples=1))).outputs
    w, T = outputs["bit_speed"][0], outputs["torque_on_bit"][0]
    agree = (w == 0.0) == (ref["bit_speed"] == 0.0)
    return (
        float(np.abs(w - ref["bit_speed"])[agree].max()),
        float(np.abs(T - ref["torque_on_bit"])[agree].max()),
    )


def speed(n: int) -> dict[str, float]:
    config = drillmc.load_config(NL4, samples=n, overrides=RANDOM)
    P = parameter_matrix(config)
    model = config.model
    cols, rock, law, top = model_columns(model)
    n_steps = round(config.t_end / config.dt)
    blocks.integrate(config, P[:2])  # compiled
    chain = (model.n, model.n_state, cols, rock, law, top, config.dt)
    speed_of_light(P[:2], *chain, 10)
    lane_speed_of_light(P[:2], *chain, 10)
    best_kernel = best_light = best_lanes = np.inf
    for _ in range(3):  # in turns, so that a busy spell of the box slows every contender
        start = time.perf_counter()
        blocks.integrate(config, P)
        best_kernel = min(best_kernel, time.perf_counter() - start)
        start = time.perf_counter()
        speed_of_light(P, *chain, n_steps)
        best_light = min(best_light, time.perf_counter() - start)
        start = time.perf_counter()
        lane_speed_of_light(P, *chain, n_steps)
        best_lanes = min(best_lanes, time.perf_counter() - start)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "nl4.h5"
        args = [
            sys.executable,
            "-m",
            "drillmc",
            "run",
            str(NL4),
            "-o",
            str(out),
            "--samples",
            str(n),
            "--quiet",
            "--set",
            RANDOM[0],
        ]
        subprocess.run(args + ["--force"], check=True)  # warm: compiled and cached
        start = time.perf_counter()
        subprocess.run(args + ["--force"], check=True)
        end_to_end = time.perf_counter() - start
    return {
        "kernel": n / best_kernel,
        "light": n / best_light,
        "lanes": n / best_lanes,
        "end_to_end": n / end_to_end,
    }


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.chain", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="the smallest sizes (CI)")
    args = parser.parse_args()
    print("| model | max error bit speed [rad/s] | torque on bit [N m] |")
    print("|---|---|---|")
    for label, dw, dT in accuracy(args.quick):
        print(f"| {label} | {dw:.2g} | {dT:.2g} |")
    n = 32 if args.quick else 512
    s = speed(n)
    print()
    print(f"| 4-DOF benchmark, {n} samples, 100 s | samples/s |")
    print("|---|---|")
    print(f"| kernel (in process) | {s['kernel']:,.0f} |")
    print(f"| speed of light (plain RK4, no events, no output) | {s['light']:,.0f} |")
    print(f"| kernel / speed of light | {s['kernel'] / s['light']:.2f} |")
    print(f"| speed of light, samples as lanes (issue 31) | {s['lanes']:,.0f} |")
    print(f"| kernel / lanes' speed of light (issue 31 asks >= 0.5) | "
          f"{s['kernel'] / s['lanes']:.2f} |")  # fmt: skip
    print(f"| end to end (drillmc run, trajectories written) | {s['end_to_end']:,.0f} |")


if __name__ == "__main__":
    main()
