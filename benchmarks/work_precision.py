"""Work against precision: ``python -m benchmarks.work_precision [--figure FILE]``.

For every integration setting (``simulation.dt``, ``refine``, ``refine_speed``) drillmc's max
|error| of the bit speed against the event-driven reference (``kernels/reference.py``, DOP853 at
rtol = atol = 1e-12), over the paper's step and linear samples and low-damping (``c_b = 0.003``,
every sample re-sticking) ones, beside its time per sample (kernel, 2 threads, the paper's step
samples); and the same for ``scipy.integrate.solve_ivp`` with the same events over ``rtol``
(one core, per sample), as the SciML benchmarks draw them. Prints a markdown table, marks the
cheapest setting whose max error is at most :data:`GOAL`, and draws the figure if asked.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numba
import numpy as np

from benchmarks import suite

#: The accuracy goal [rad/s]: max |error| of the bit speed on every sample.
GOAL = 5e-4
#: What is measured: the cases (shape, c_b, samples), the settings, solve_ivp's tolerances and
#: the samples timed; ``--quick`` the smallest (CI).
FULL = {
    "cases": (("step", 0.03, 48), ("linear", 0.03, 48), ("step", 0.003, 16)),
    "dts": (0.01, 0.005, 0.0025),
    "refines": (1, 2, 4, 8, 16),
    "speeds": (2.0, 4.0, 8.0),
    "rtols": (1e-3, 1e-4, 1e-5, 1e-6, 1e-8),
    "timed": 1024,
}
QUICK = {
    "cases": (("step", 0.03, 4),),
    "dts": (0.01,),
    "refines": (4, 16),
    "speeds": (4.0,),
    "rtols": (1e-4,),
    "timed": 64,
}


def _cases(size: dict) -> list[tuple[object, np.ndarray, np.ndarray]]:
    """Each case's configuration, parameter rows and reference bit speed."""
    out = []
    for shape, c_b, n in size["cases"]:
        config = suite.drillmc.load_config(
            None, samples=n, overrides=[f"transition.shape={shape}", f"parameters.c_b={c_b}"]
        )
        P = suite.drillmc.parameter_matrix(config)
        _, ref = suite.reference_runs(config, P)
        out.append((config, P, ref))
        print(f"  reference: {shape}, c_b {c_b}, {n} samples", file=sys.stderr, flush=True)
    return out


def drillmc_rows(cases, size: dict) -> list[dict]:
    numba.set_num_threads(2)
    n_timed = size["timed"]
    timed = suite.paper("step", n_timed)
    P_timed = suite.drillmc.parameter_matrix(timed)
    rows = []
    for dt, refine, speed in itertools.product(size["dts"], size["refines"], size["speeds"]):
        if refine == 1 and speed != size["speeds"][0]:
            continue  # no refinement: refine_speed does not matter
        try:
            settings = {"dt": dt, "refine": refine, "refine_speed": speed}
            errors = [
                suite.max_error(
                    suite.drillmc.integrate(config.replace(**settings), P, dtype="float64")[0], ref
                )
                for config, P, ref in cases
            ]
            config = timed.replace(**settings)
        except suite.drillmc.ConfigError as exc:  # a dt the step-size check refuses
            print(f"  dt {dt}: {exc}", file=sys.stderr)
            continue
        seconds = suite.kernel_seconds(config, P_timed, 2, 2)
        rows.append(
            {
                "method": "drillmc",
                "dt": dt,
                "refine": refine,
                "refine_speed": speed,
                "max_err": max(errors),
                "errors": errors,
                "us_per_sample": 1e6 * seconds / n_timed,
            }
        )
    return rows


def ivp_rows(cases, size: dict) -> list[dict]:
    config, P, ref = cases[0]
    n = min(8, len(P))
    rows = []
    for rtol in size["rtols"]:
        seconds, w = suite.reference_runs(
            config, P[:n], rtol=rtol, atol=rtol * 1e-3, method="RK45"
        )
        rows.append(
            {
                "method": "solve_ivp RK45",
                "rtol": rtol,
                "max_err": suite.max_error(w, ref[:n]),
                "us_per_sample": 1e6 * seconds / n,
            }
        )
    return rows


def cheapest(rows: list[dict]) -> dict | None:
    """The fastest drillmc setting that meets :data:`GOAL` on every case."""
    ok = [r for r in rows if r["method"] == "drillmc" and r["max_err"] <= GOAL]
    return min(ok, key=lambda r: r["us_per_sample"]) if ok else None


def table(rows: list[dict]) -> str:
    best = cheapest(rows)
    lines = [
        "| method | dt [ms] | refine | refine_speed [rad/s] | rtol | max err w [rad/s] "
        "| step / linear / low damping | µs per sample |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["method"], r["us_per_sample"])):
        mark = " **(cheapest meeting the goal)**" if r is best else ""
        if r["method"] == "drillmc":
            per = " / ".join(f"{e:.1e}" for e in r["errors"])
            lines.append(
                f"| drillmc | {r['dt'] * 1e3:g} | {r['refine']} | {r['refine_speed']:g} "
                f"| — | {r['max_err']:.2e}{mark} | {per} | {r['us_per_sample']:.0f} |"
            )
        else:
            lines.append(
                f"| {r['method']} | — | — | — | {r['rtol']:g} | {r['max_err']:.2e} "
                f"| step only | {r['us_per_sample']:,.0f} |"
            )
    return "\n".join(lines)


def figure(rows: list[dict], path: Path) -> None:
    from matplotlib.figure import Figure  # noqa: PLC0415

    fig = Figure(figsize=(6.5, 4.0), layout="constrained")
    ax = fig.subplots()
    for refine, marker in zip(
        sorted({r["refine"] for r in rows if "refine" in r}), "o^sDv", strict=False
    ):
        pts = [r for r in rows if r["method"] == "drillmc" and r["refine"] == refine]
        ax.scatter(
            [r["us_per_sample"] for r in pts],
            [r["max_err"] for r in pts],
            marker=marker,
            label=f"drillmc, refine {refine}",
        )
    ivp = [r for r in rows if r["method"] != "drillmc"]
    ax.plot(
        [r["us_per_sample"] for r in ivp],
        [r["max_err"] for r in ivp],
        "k.-",
        label="solve_ivp RK45 (rtol 1e-3 .. 1e-8), one core",
    )
    ax.axhline(GOAL, color="C3", ls="--", label=f"goal {GOAL:g} rad/s")
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="time per sample [µs]",
        ylabel="max |error| of the bit speed [rad/s]",
        title="Work against precision",
    )
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=150)


def main() -> None:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.work_precision", description=__doc__
    )
    parser.add_argument("--figure", type=Path, help="draw the figure into this file")
    parser.add_argument("--quick", action="store_true", help="the smallest sizes (CI)")
    args = parser.parse_args()
    start = time.perf_counter()
    size = QUICK if args.quick else FULL
    cases = _cases(size)
    rows = drillmc_rows(cases, size) + ivp_rows(cases, size)
    print(table(rows))
    best = cheapest(rows)
    if best is not None:
        print(
            f"\ncheapest setting with max error <= {GOAL:g} rad/s: dt = {best['dt']} s, refine "
            f"= {best['refine']}, refine_speed = {best['refine_speed']} rad/s "
            f"({best['us_per_sample']:.0f} µs per sample)"
        )
    if args.figure:
        figure(rows, args.figure)
    print(f"({time.perf_counter() - start:.0f} s)", file=sys.stderr)


if __name__ == "__main__":
    main()
