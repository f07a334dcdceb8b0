"""Which model, read by which sensor, is the rig? ``python -m benchmarks.rig_comparison [--out
DIR] [--jobs N] [--seeds N] [CANDIDATE ...]``.

The candidates are models of ``configs/rig_*.toml`` x readings of the torque channel x
instruments (issue 28): the four best models of drillmc 0.9.0's comparison (``2dof_stribeck``,
``1dof``, ``2dof``, ``2dof_coulomb``) and the one the rig's physics suggests, a single disc on
the soft shaft with the Stribeck law (``1dof_stribeck``), each with the torque read in the shaft
above the bit
(``string``) or on the bit (``bit``), through an ideal instrument (``none``) or a fitted
first-order lag on both channels (``lag``: ``tau_torque`` and ``tau_speed`` fitted, counted as
parameters), named ``MODEL-READING-INSTRUMENT`` (``2dof_stribeck-bit-lag``); ``--all`` adds the
other three models. Each is calibrated on the rig record of Real et al. (2018),
``tests/data/175_completo_1.mat``, over the fit window 37-41 s by the default search and cost
(the same budget rule for every candidate: 15 candidates a parameter, at most 200 generations,
then the polish; no posterior), validated without refitting on 41-45 s, a window none of them
saw, and ranked with ``drillmc compare``; each fit is ``--restarts`` independent searches,
the best polished. Every candidate's bit inertia (its string's last ``J``) is searched from
the record's own lowest estimate up, :data:`benchmarks.rig_inertia.BIT_INERTIA_LOW` (the
torque channel's inertia term, regressed window by window: ``python -m
benchmarks.rig_inertia``). The winner is then fitted again from ``--seeds`` - 1
other seeds, and the spread of its validation cost printed.

Each fit is one ``drillmc calibrate`` child process (``--jobs`` at once, the longest first,
each on ``--threads`` = cores / jobs), timed, under one progress bar. Prints a markdown table of
the seconds and peak memory of each, the seeds' spread, and the path of the comparison
(``DIR/rig.md``, ``DIR/rig.h5``, ``DIR/rig.*.png``).
"""

from __future__ import annotations

import argparse
import os
import sys
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import h5py

from benchmarks import suite
from benchmarks.calibration import MAT_OPTIONS, RECORD
from benchmarks.rig_inertia import bit_inertia_bound

ROOT = Path(__file__).resolve().parents[1]
#: The models (configs/rig_<name>.toml): the four best of 0.9.0's comparison; the one the rig's
#: physics suggests, a single disc on the soft shaft with the Stribeck law (the limit the
#: two-inertia Stribeck fits tend to once the bit's inertia is bounded by the record:
#: configs/rig_1dof_stribeck.toml); then the others (``--all``).
BEST_MODELS = ("2dof_stribeck", "1dof", "2dof", "2dof_coulomb")
ADDED_MODELS = ("1dof_stribeck",)
MODELS = BEST_MODELS + ADDED_MODELS
OTHER_MODELS = ("3dof", "field_1dof", "field_2dof")
READINGS = ("string", "bit")
INSTRUMENTS = ("none", "lag")
WOB_COLUMN = ",wob=WOB_Sample_175_complete"
WINDOWS = ["--window", "37", "41", "--validate", "41", "45"]
#: Independent searches of every fit (the same for every candidate); the searches end in
#: more than one minimum (docs/rig.md, "The searches' reproducibility"; ``benchmarks.rig_search``).
RESTARTS = 2


def candidates(models: tuple[str, ...]) -> list[str]:
    """``MODEL-READING-INSTRUMENT`` for every model, reading and instrument."""
    return [f"{m}-{r}-{i}" for m in models for r in READINGS for i in INSTRUMENTS]


def longest_first(names: list[str]) -> list[str]:
    """``names`` in the order the comparison starts their fits: the longest first, so that the
    last to end are short and the two slots end together (the fits of the paper's model first,
    whose Sobol' population scipy rounds up to a power of two, 256 for its 9 parameters with a
    lag, against 15 a parameter; then a lag's two more parameters before an ideal instrument;
    then more inertias before fewer), each group in its given order: what each model's
    configs/rig_<model>.toml says it is."""
    import drillmc  # noqa: PLC0415

    models = {n.split("-")[0] for n in names}
    layer = {m: drillmc.load_config(ROOT / "configs" / f"rig_{m}.toml").model for m in models}

    def work(name: str) -> tuple[bool, bool, int]:
        model, _, instrument = name.split("-")
        return (not layer[model].paper, instrument != "lag", -layer[model].n)

    return sorted(names, key=work)


def model_file(name: str, where: Path) -> Path:
    """The candidate's model: its configs/rig_<model>.toml with its [sensors] table."""
    model, reading, instrument = name.split("-")
    import drillmc  # noqa: PLC0415

    raw = drillmc.load_config(ROOT / "configs" / f"rig_{model}.toml").to_dict()
    if (reading, instrument) != ("string", "none"):
        raw["sensors"] = {"torque": reading, "instrument": instrument}
    path = where / f"rig_{name}.toml"
    path.write_text(drillmc.config_from_dict(raw).to_toml())
    return path


def bit_inertia_bounds(model: Path) -> list[str]:
    """``drillmc calibrate``'s ``--bounds`` of the bit inertia of ``model`` (a model file):
    :func:`benchmarks.rig_inertia.bit_inertia_bound`."""
    import drillmc  # noqa: PLC0415

    ((name, (lo, hi)),) = bit_inertia_bound(drillmc.load_config(model)).items()
    return ["--bounds", f"{name}={lo!r}:{hi!r}"]


def calibrate(
    name: str, out: Path, seed: int, threads: int, reuse: bool = False, restarts: int = 1
) -> tuple[str, float, int, Path]:
    """Fit and validate one candidate (one child process); its seconds, peak memory, file
    (``reuse``: a fit file of it already in ``out``, verified, instead: 0 s)."""
    data, options = RECORD, [*MAT_OPTIONS[:-1], MAT_OPTIONS[-1] + WOB_COLUMN]
    fit = out / (f"rig_{name}.fit.h5" if seed == 0 else f"rig_{name}.seed{seed}.fit.h5")
    if reuse and fit.exists():
        suite.run_process([sys.executable, "-m", "drillmc", "verify", str(fit)])
        return name, 0.0, 0, fit
    model = model_file(name, out / "models")
    p = suite.run_process(
        [
            sys.executable,
            "-m",
            "drillmc",
            "calibrate",
            str(data),
            "-o",
            str(fit),
            *WINDOWS,
            *options,
            "--model",
            str(model),
            *bit_inertia_bounds(model),
            "--seed",
            str(seed),
            "--restarts",
            str(restarts),
            "--threads",
            str(threads),
            "--quiet",
            "--force",
        ]
    )
    return name, p.seconds, p.peak_rss, fit


def main() -> None:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.rig_comparison",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "candidates",
        nargs="*",
        metavar="CANDIDATE",
        help="MODEL-READING-INSTRUMENT candidates to fit (default: the four "
        "best models of 0.9.0 and the single-disc Stribeck model x readings x "
        f"instruments, {len(candidates(MODELS))})",
    )
    parser.add_argument(
        "--all",
        action="store_true",
        help=f"every model, also {', '.join(OTHER_MODELS)} "
        f"({len(candidates(MODELS + OTHER_MODELS))} candidates)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=ROOT / "results" / "rig",
        help="directory for the fits and the comparison (default: results/rig)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=2,
        help="fits at once (default 2; each gets cores/jobs threads)",
    )
    parser.add_argument(
        "--seeds", type=int, default=3, help="seeds the winner is fitted from, 0 first (default 3)"
    )
    parser.add_argument(
        "--restarts",
        type=int,
        default=RESTARTS,
        help=f"independent searches of each fit (default {RESTARTS})",
    )
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="take a candidate's fit already in DIR (verified) instead of "
        "fitting it again: finish a comparison that was stopped",
    )
    args = parser.parse_args()
    allowed = candidates(MODELS + OTHER_MODELS)
    names = args.candidates or candidates(MODELS + (OTHER_MODELS if args.all else ()))
    unknown = sorted(set(names) - set(allowed))
    if unknown:
        parser.error(
            f"unknown candidate {', '.join(unknown)}; allowed: MODEL-READING-"
            f"INSTRUMENT, MODEL one of {', '.join(MODELS + OTHER_MODELS)}, "
            f"READING one of {', '.join(READINGS)}, INSTRUMENT one of "
            f"{', '.join(INSTRUMENTS)}"
        )
    if args.jobs < 1 or args.seeds < 1:
        parser.error("--jobs and --seeds must be at least 1")
    threads = max(1, (os.cpu_count() or 1) // args.jobs)
    (args.out / "models").mkdir(parents=True, exist_ok=True)
    print(f"record: {RECORD}; {len(names)} candidates, {args.jobs} at once", file=sys.stderr)
    from tqdm import tqdm  # noqa: PLC0415

    done = {}
    with (
        tqdm(total=len(names) + args.seeds - 1, unit="fit", desc="rig comparison") as bar,
        ThreadPoolExecutor(args.jobs) as pool,
    ):
        started = [
            pool.submit(calibrate, n, args.out, 0, threads, args.reuse, args.restarts)
            for n in longest_first(names)
        ]
        for future in as_completed(started):  # the bar moves as each fit ends
            name, seconds, rss, fit = future.result()
            done[name] = (seconds, rss, fit)
            bar.set_postfix_str(f"{name} {seconds:.0f} s")
            bar.update()
        rows = [(name, *done[name][:2]) for name in names]  # the candidates' order, as given
        fits = {name: done[name][2] for name in names}
        p = suite.run_process(
            [
                sys.executable,
                "-m",
                "drillmc",
                "compare",
                *map(str, fits.values()),
                "-o",
                str(args.out / "rig"),
                "--quiet",
            ]
        )
        rows.append(("compare", p.seconds, p.peak_rss))
        winner = _winner(args.out / "rig.h5")
        costs = {0: _validation_cost(fits[winner])}

        def again(s: int) -> tuple[str, float, int, Path]:
            return calibrate(winner, args.out, s, threads, args.reuse, args.restarts)

        for _, seconds, rss, fit in pool.map(again, range(1, args.seeds)):
            seed = len(costs)
            costs[seed] = _validation_cost(fit)
            rows.append((f"{winner} seed {seed}", seconds, rss))
            bar.update()
    print("| candidate | wall time [s] | peak memory [GB] |\n|---|---|---|")
    for name, seconds, rss in rows:
        print(f"| {name} | {seconds:.0f} | {rss / 1e9:.2f} |")
    print(f"| all (wall, {args.jobs} at once) | {bar.format_dict['elapsed']:.0f} | |")
    spread = (max(costs.values()) - min(costs.values())) / min(costs.values())
    print(
        f"\nwinner: {winner}; validation cost by seed: "
        + ", ".join(f"{s}: {c:.5g}" for s, c in costs.items())
        + f"; spread {100 * spread:.2f} % of the lowest"
    )
    print(f"comparison: {args.out / 'rig.md'}")


def _winner(comparison: Path) -> str:
    """The candidate ``drillmc compare`` ranks first (its fit file's ``rig_<name>`` label)."""
    with h5py.File(comparison) as f:
        labels = [x.decode() if isinstance(x, bytes) else str(x) for x in f["label"][:]]
        first = labels[int(f["rank"][:].argmin())]
    return first.removeprefix("rig_")


def _validation_cost(fit: Path) -> float:
    with h5py.File(fit) as f:
        return float(f.attrs["validate_cost"])


if __name__ == "__main__":
    main()
