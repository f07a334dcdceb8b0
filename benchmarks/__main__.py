"""drillmc against its alternatives, in one process: ``python -m benchmarks [--quick]``.

Prints a markdown table (samples/s, ratio to drillmc's kernel, max error against the event-driven
reference on shared samples), the rate per RK4 step beside the speed of light, memory, scaling and
the performance goals; writes the same as JSON with the machine, versions, threads and date.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

import numba
import numpy as np

from benchmarks import chain, suite

SHAPES = ("step", "linear")
#: The naive port's step [s]: what such a port is written with (its error does not fall with dt
#: where a sample re-sticks, so a finer step buys it little).
NAIVE_DT = 0.005
FULL = {
    "samples": 10_000,
    "reference": 20,
    "naive": 100,
    "naive_fine": 10,
    "memory": 100_000,
    "scaling": (1_000, 10_000, 100_000),
    "t_ends": (50.0, 100.0, 200.0),
    "scale_n": 1_000,
    "repeat": 3,
    "summary_only": 100_000,
}
QUICK = {
    "samples": 512,
    "reference": 3,
    "naive": 16,
    # not run: its cost is its 200,000 Python steps, whatever the samples (numpy across them),
    # 50 s of CI's two lanes for a row the 5 ms one already runs the code of
    "naive_fine": 0,
    "memory": 2_000,
    "scaling": (256, 512),
    "t_ends": (20.0, 40.0),
    "scale_n": 128,
    "repeat": 1,
    "summary_only": 2_000,
}


def machine() -> dict[str, object]:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import h5py  # noqa: PLC0415
    import llvmlite  # noqa: PLC0415
    import scipy  # noqa: PLC0415

    return {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "threads": numba.config.NUMBA_NUM_THREADS,
        "versions": {
            "python": platform.python_version(),
            "drillmc": suite.drillmc.__version__,
            "numpy": np.__version__,
            "numba": numba.__version__,
            "llvmlite": llvmlite.__version__,
            "scipy": scipy.__version__,
            "h5py": h5py.__version__,
        },
    }


def comparison(size: dict, rows: list[dict], log) -> dict[str, float]:
    """The contenders, both shapes; returns the rates the goals need."""
    n = size["samples"]
    key: dict[str, float] = {}
    for shape in SHAPES:
        config = suite.paper(shape, n)
        P = suite.drillmc.parameter_matrix(config)
        shared = P[: size["reference"]]
        steps = round(config.t_end / config.dt)
        runs = [suite.reference_runs(config, shared) for _ in range(size["repeat"])]
        ref_s, ref_w = min(r[0] for r in runs), runs[0][1]  # best of, like the others
        w, _, _ = suite.drillmc.integrate(config, shared, dtype="float64")
        err_drillmc = suite.max_error(w, ref_w)

        def add(name, threads, seconds, samples, error, note="", shape=shape, steps=steps):
            rows.append(
                {
                    "contender": name,
                    "shape": shape,
                    "threads": threads,
                    "samples_per_s": samples / seconds,
                    "ns_per_sample_step": seconds / samples / steps * 1e9,
                    "max_err": error,
                    "note": note,
                }
            )
            log(f"  {name}, {shape}, {threads} thread(s): {samples / seconds:,.0f} samples/s")
            return samples / seconds

        for threads in (1, 2):
            # taken in turns, best of each: a shared machine's slow spells hit both alike
            times = [
                (
                    suite.kernel_seconds(config, P, threads, 1),
                    suite.speed_of_light_seconds(config, P, threads, 1),
                )
                for _ in range(size["repeat"])
            ]
            s = min(k for k, _ in times)
            key[f"kernel_{shape}_{threads}"] = add(
                "drillmc kernel (in memory)", threads, s, n, err_drillmc
            )
            s = min(sol for _, sol in times)
            key[f"sol_{shape}_{threads}"] = add(
                "speed of light (no events, no output)", threads, s, n, None
            )
        # without and with output.fsync in turns, best of each (what durability costs)
        times = [
            (suite.run_seconds(config, 2, 1), suite.run_seconds(config, 2, 1, fsync=True))
            for _ in range(size["repeat"])
        ]
        key[f"run_{shape}_2"] = add(
            "drillmc.run in process (no start-up)",
            2,
            min(t for t, _ in times),
            n,
            err_drillmc,
            "kernel and overlapped HDF5 write",
        )
        key[f"run_fsync_{shape}_2"] = add(
            "drillmc.run in process, output.fsync = true",
            2,
            min(t for _, t in times),
            n,
            err_drillmc,
            "every block forced to the disk",
        )
        with tempfile.TemporaryDirectory() as cache:
            cold = suite.cli_run(shape, n, 2, cache_dir=cache)  # compiles into an empty cache
            warm = min(
                (suite.cli_run(shape, n, 2, cache_dir=cache) for _ in range(size["repeat"])),
                key=lambda p: p.seconds,
            )
        add(
            "drillmc end to end, cold (JIT compile)",
            2,
            cold.seconds,
            n,
            err_drillmc,
            "CLI, TOML to complete HDF5",
        )
        key[f"e2e_{shape}_2"] = add(
            "drillmc end to end, warm (cache)",
            2,
            warm.seconds,
            n,
            err_drillmc,
            "CLI, TOML to complete HDF5",
        )
        warm1 = min(
            (suite.cli_run(shape, n, 1) for _ in range(size["repeat"])), key=lambda p: p.seconds
        )
        key[f"e2e_{shape}_1"] = add(
            "drillmc end to end, warm (cache)",
            1,
            warm1.seconds,
            n,
            err_drillmc,
            "CLI, TOML to complete HDF5",
        )
        key[f"e2e_peak_{n}"] = max(key.get(f"e2e_peak_{n}", 0), warm.peak_rss)
        name = "scipy event-driven reference (DOP853, rtol 1e-12)"
        key[f"reference_{shape}"] = add(name, 1, ref_s, len(shared), 0.0, "kernels/reference.py")
        runs = [
            suite.reference_runs(config, shared, rtol=1e-6, atol=1e-9, method="RK45")
            for _ in range(size["repeat"])
        ]
        s, w = min(r[0] for r in runs), runs[0][1]
        key[f"ivp6_{shape}"] = add(
            "solve_ivp (RK45) with the same events, rtol 1e-6",
            1,
            s,
            len(shared),
            suite.max_error(w, ref_w),
        )
        s, w = suite.naive_run(config, P[: size["naive"]], NAIVE_DT)
        err = suite.max_error(w[: len(shared)], ref_w)
        add(
            "naive NumPy port (Karnopp law per stage), dt 5 ms",
            1,
            s,
            size["naive"],
            err,
            "kernels/naive.py",
        )
        if size["naive_fine"]:
            s, w = suite.naive_run(config, shared[: size["naive_fine"]], NAIVE_DT / 10)
            err = suite.max_error(w, ref_w[: size["naive_fine"]])
            add(
                "naive NumPy port, dt 0.5 ms",
                1,
                s,
                size["naive_fine"],
                err,
                "falls with dt only where no sample re-sticks",
            )
    return key


def memory(size: dict, log) -> dict[str, object]:
    out: dict[str, object] = {}
    for n in (size["memory"] // 10, size["memory"]):
        p = suite.cli_run("step", n, 2, extra=("--set", "simulation.t_end=20.0"))
        out[str(n)] = {
            "seconds": p.seconds,
            "peak_rss": p.peak_rss,
            "rss": [(round(t, 2), r) for t, r in p.rss[:: max(1, len(p.rss) // 50)]],
        }
        log(f"  {n} samples, t_end 20 s: {p.seconds:.1f} s, peak RSS {p.peak_rss / 2**20:.0f} MiB")
    n = size["summary_only"]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "summary.h5"
        p = suite.run_process(
            [
                sys.executable,
                "-m",
                "drillmc",
                "run",
                str(suite.CONFIGS / "paper_step.toml"),
                "-o",
                str(path),
                "--samples",
                str(n),
                "--set",
                "output.trajectories=false",
                "--quiet",
            ]
        )
        out["summary_only"] = {
            "samples": n,
            "seconds": p.seconds,
            "peak_rss": p.peak_rss,
            "bytes_per_sample": path.stat().st_size / n,
        }
    log(
        f"  summary-only, {n} samples, T 100 s: {p.seconds:.1f} s ({n / p.seconds:,.0f} "
        f"samples/s), peak RSS {p.peak_rss / 2**20:.0f} MiB, "
        f"{out['summary_only']['bytes_per_sample']:.0f} bytes a sample"
    )
    warm = suite.cli_run("step", 100, 2)
    out["warm_100_seconds"] = warm.seconds
    log(f"  warm drillmc run of 100 samples: {warm.seconds:.2f} s")
    out.update(startup(size))
    log(f"  drillmc info: {out['info_seconds']:.2f} s, --help: {out['help_seconds']:.2f} s")
    return out


def startup(size: dict) -> dict[str, float]:
    """Start-up of the reading commands (best of ``repeat`` + 2): they import no numba."""
    config = suite.paper("step", 40, t_end=10.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "small.h5"
        suite.drillmc.run(config, path, progress=False).close()
        times = {}
        for name, args in (("info", ["info", str(path)]), ("help", ["--help"])):
            runs = [
                suite.run_process([sys.executable, "-m", "drillmc", *args])
                for _ in range(size["repeat"] + 2)
            ]
            times[f"{name}_seconds"] = min(p.seconds for p in runs)
    return times


def scaling(size: dict, log) -> list[dict]:
    out = []
    numba.set_num_threads(2)
    for n in size["scaling"]:
        t_end = 20.0 if n >= 100_000 else 100.0
        config = suite.paper("step", n, t_end=t_end)
        P = suite.drillmc.parameter_matrix(config)
        s = suite.kernel_seconds(config, P, 2, 1)
        out.append(
            {
                "samples": n,
                "t_end": t_end,
                "dt": config.dt,
                "seconds": s,
                "samples_per_s_at_100s": n / s * t_end / 100.0,
            }
        )
    for t_end in size["t_ends"]:
        config = suite.paper("step", size["scale_n"], t_end=t_end)
        s = suite.kernel_seconds(config, suite.drillmc.parameter_matrix(config), 2, 1)
        out.append({"samples": size["scale_n"], "t_end": t_end, "dt": config.dt, "seconds": s})
    for dt in (0.0025, 0.005, 0.01):
        config = suite.paper("step", size["scale_n"], dt=dt, output_dt=0.01)
        s = suite.kernel_seconds(config, suite.drillmc.parameter_matrix(config), 2, 1)
        out.append({"samples": size["scale_n"], "t_end": config.t_end, "dt": dt, "seconds": s})
    for row in out:
        log(
            f"  {row['samples']} samples, T {row['t_end']:g} s, dt {row['dt'] * 1e3:g} ms: "
            f"{row['seconds']:.2f} s"
        )
    return out


def goals(key: dict[str, float], mem: dict, size: dict) -> list[tuple[str, str, bool]]:
    out = []
    for shape in SHAPES:
        r = key[f"kernel_{shape}_2"] / key[f"sol_{shape}_2"]
        out.append(
            (
                f"kernel >= 70 % of the speed of light per sample-step ({shape}, 2 threads)",
                f"{100 * r:.0f} %",
                r >= 0.7,
            )
        )
        r = key[f"e2e_{shape}_2"] / key[f"sol_{shape}_2"]
        out.append(
            (
                f"end to end >= 50 % of the speed of light ({shape}, 2 threads)",
                f"{100 * r:.0f} %",
                r >= 0.5,
            )
        )
        r = key[f"kernel_{shape}_2"] / key[f"e2e_{shape}_2"] - 1
        out.append(
            (
                f"end to end within 15 % of the kernel alone ({shape})",
                f"+{100 * r:.0f} %",
                r <= 0.15,
            )
        )
        r = key[f"kernel_{shape}_2"] / key[f"run_{shape}_2"] - 1
        out.append(
            (f"... in process, start-up excluded ({shape}; no goal)", f"+{100 * r:.0f} %", True)
        )
        r = key[f"run_{shape}_2"] / key[f"run_fsync_{shape}_2"] - 1
        out.append(
            (
                f"output.fsync costs (a setting, off by default, as > 5 %; {shape})",
                f"{100 * r:+.1f} %",
                True,
            )
        )
        r = key[f"kernel_{shape}_2"] / key[f"kernel_{shape}_1"]
        out.append((f"1 -> 2 threads >= 1.8x, kernel ({shape})", f"{r:.2f}x", r >= 1.8))
        r = key[f"e2e_{shape}_2"] / key[f"e2e_{shape}_1"]
        out.append((f"1 -> 2 threads, end to end ({shape}; no goal)", f"{r:.2f}x", True))
        r1 = key[f"kernel_{shape}_1"] / key[f"reference_{shape}"]
        r2 = key[f"kernel_{shape}_1"] / key[f"ivp6_{shape}"]
        out.append(
            (
                f"per core: x reference / x solve_ivp rtol 1e-6 ({shape}; expect 100-1000x)",
                f"{r1:,.0f}x / {r2:,.0f}x",
                r2 >= 100,
            )
        )
    big, small = mem[str(size["memory"])]["peak_rss"], mem[str(size["memory"] // 10)]["peak_rss"]
    out.append(
        (
            f"peak memory at {size['memory']} samples (t_end 20 s) < 1.5 GB",
            f"{big / 1e9:.2f} GB",
            big < 1.5e9,
        )
    )
    out.append(
        (
            "... and within 2x of the run with 10x fewer samples",
            f"{big / small:.2f}x",
            big / small <= 2,
        )
    )
    out.append(
        (
            "warm drillmc run of 100 samples < 3 s",
            f"{mem['warm_100_seconds']:.2f} s",
            mem["warm_100_seconds"] < 3,
        )
    )
    so = mem["summary_only"]
    out.append(
        (
            f"summary-only run of {so['samples']} samples (T 100 s): peak memory < 1 GB",
            f"{so['peak_rss'] / 1e9:.2f} GB",
            so["peak_rss"] < 1e9,
        )
    )
    out.append(
        (
            "... its file < 300 bytes a sample",
            f"{so['bytes_per_sample']:.0f} bytes",
            so["bytes_per_sample"] < 300,
        )
    )
    rate = so["samples"] / so["seconds"] / key["e2e_step_2"]
    out.append(
        (
            "... >= 1.3x the samples/s of the 10,000-sample run with trajectories",
            f"{rate:.2f}x",
            rate >= 1.3,
        )
    )
    out.append(
        (
            "drillmc info start-up (no numba; issue 13 asks <= 0.3 s)",
            f"{mem['info_seconds']:.2f} s",
            mem["info_seconds"] <= 0.3,
        )
    )
    out.append(
        (
            "drillmc --help start-up (issue 13 asks <= 0.3 s)",
            f"{mem['help_seconds']:.2f} s",
            mem["help_seconds"] <= 0.3,
        )
    )
    return out


def markdown(result: dict) -> str:
    lines = [
        f"drillmc benchmarks, {result['machine']['date']}, {result['machine']['cpu']}, "
        f"{result['machine']['cores']} cores; paper configuration (T = 100 s, dt = "
        f"{suite.drillmc.load_config(None).dt * 1e3:g} ms, refined 16 times near zero speed, "
        f"output every 10 ms, float32), {result['size']['samples']} samples per shape.",
        "",
        "| contender | shape | threads | samples/s | ns per sample-step | x drillmc kernel "
        "| max err [rad/s] | note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    kernel = {
        (r["shape"], r["threads"]): r["samples_per_s"]
        for r in result["rows"]
        if r["contender"].startswith("drillmc kernel")
    }
    for r in result["rows"]:
        ratio = (
            r["samples_per_s"]
            / kernel[(r["shape"], r["threads"] if r["threads"] in (1, 2) else 1)]
        )
        err = "—" if r["max_err"] is None else f"{r['max_err']:.1e}"
        lines.append(
            f"| {r['contender']} | {r['shape']} | {r['threads']} | {r['samples_per_s']:,.1f} | "
            f"{r['ns_per_sample_step']:.1f} | {ratio:.3g} | {err} | {r['note']} |"
        )
    lines += ["", "| goal | measured | met |", "|---|---|---|"]
    lines += [f"| {g} | {v} | {'yes' if ok else '**no**'} |" for g, v, ok in result["goals"]]
    lines += ["", "| samples | T [s] | dt [ms] | kernel, 2 threads [s] |", "|---|---|---|---|"]
    lines += [
        f"| {s['samples']} | {s['t_end']:g} | {s['dt'] * 1e3:g} | {s['seconds']:.2f} |"
        for s in result["scaling"]
    ]
    return "\n".join(lines)


def chain_table(rates: dict[str, float]) -> str:
    """The 4-DOF benchmark's rows: the chain kernel, its speed of light, end to end."""
    lines = [
        "| 4-DOF benchmark (configs/navarro_lopez_4dof.toml), 2 threads | samples/s |",
        "|---|---|",
    ]
    for key, label in (
        ("kernel", "chain kernel (in memory)"),
        ("light", "its speed of light (plain RK4 of the same chain)"),
        ("end_to_end", "drillmc end to end, warm (cache)"),
    ):
        lines.append(f"| {label} | {rates[key]:,.0f} |")
    lines.append(f"| kernel / speed of light | {rates['kernel'] / rates['light']:.2f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="the smallest sizes (CI)")
    parser.add_argument(
        "--json",
        type=Path,
        help="where to write the JSON (default: benchmarks/results/<date>.json)",
    )
    args = parser.parse_args()
    size = QUICK if args.quick else FULL

    def log(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    result: dict[str, object] = {"machine": machine(), "size": size, "rows": []}
    log("comparison:")
    key = comparison(size, result["rows"], log)
    log("memory:")
    result["memory"] = memory(size, log)
    log("scaling:")
    result["scaling"] = scaling(size, log)
    result["goals"] = goals(key, result["memory"], size)
    log("chain (4-DOF benchmark):")
    result["chain"] = chain.speed(32 if args.quick else 512)
    text = markdown(result)
    text += "\n\n" + chain_table(result["chain"])
    print(text)
    target = args.json or (
        suite.ROOT
        / "benchmarks"
        / "results"
        / f"{result['machine']['date'][:19].replace(':', '')}.json"
    )
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(result, indent=1, default=float))
    log(f"wrote {target}")


if __name__ == "__main__":
    main()
