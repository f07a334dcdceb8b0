"""The site's figures, drawn at build time (mkdocs-gen-files, ``mkdocs.yml``) by drillmc itself
from small seeded runs in one process (numba's compile dominates, so few runs):

- the paper's study at 256 samples a shape, as ``drillmc reproduce --samples 256`` runs it (Figs.
  4-6, P(stuck), the distributions, the step's and both compared; the stability map, 64 samples a
  cell, and the Sobol indices, n = 256), drawn by ``drillmc plot``;
- a short calibration against the rig excerpt ``tests/data/rig_175_window.csv`` (60 generations of
  8 candidates a parameter and a 30-step posterior, instead of 200 of 15 and 1,200: the figures'
  look, not the documented fit), drawn by ``drillmc plot``;
- the mode shapes of the 4-DOF benchmark (``drillmc modes --plot``).

They go into the site as ``figures/<name>.png`` and never into git. ``DRILLMC_DOCS_FIGURES=off``
draws a labelled placeholder for each instead (seconds, for editing the prose:
``DRILLMC_DOCS_FIGURES=off mkdocs serve``). The README's one figure is the only one committed;
regenerate it with::

    python docs/gen/figures.py --readme docs/images/envelope.png
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RIG = ROOT / "tests" / "data" / "rig_175_window.csv"
NL4 = ROOT / "configs" / "navarro_lopez_4dof.toml"
SAMPLES = 256
#: The short calibration: differential evolution's generations and candidates a parameter (for
#: the fit and its constant-friction baseline), and the posterior's steps (the fewest it takes).
GENERATIONS, COULOMB_GENERATIONS, POPULATION, POSTERIOR_STEPS = 60, 30, 8, 30
FIGURES = (
    "fig4_convergence",
    "fig5_bit_speed_envelope",
    "fig6_torque_envelope",
    "stuck_probability",
    "distributions",
)
#: Every figure the pages show, by the name they show it under (figures/<name>.png).
NAMES = (
    *(f"{prefix}_{name}" for prefix in ("compare", "step") for name in FIGURES),
    "map_stick_slip_map",
    "sobol_sobol_indices",
    "controllers_controller_map",
    "rig_signals",
    "rig_cycles",
    "rig_posterior",
    "rig_predictive",
    "modes_nl4",
)


def draw(out: Path) -> list[Path]:
    """Run the small studies and draw every figure of :data:`NAMES` into ``out``."""
    from drillmc import calibration, design, drawing, ensemble, post, report, sensitivity, sweep  # noqa: PLC0415, I001
    from drillmc.cli import main  # noqa: PLC0415
    from drillmc.measurement import read_measurement  # noqa: PLC0415

    work = out / "runs"
    work.mkdir()
    shapes = [work / f"{shape}.h5" for shape in report.SHAPES]
    for shape, path in zip(report.SHAPES, shapes, strict=True):  # as `drillmc reproduce` does
        ensemble.run(report.paper_config(shape, SAMPLES), path, progress=False).close()
        post.post_file(path)
    step = report.paper_config("step")
    sweep.run(
        step.replace(n_samples=report.MAP_SAMPLES),
        design.parse_grids(report.MAP_GRID),
        work / "map.h5",
        progress=False,
    )
    sensitivity.run(
        step.replace(n_samples=report.SOBOL_SAMPLES), work / "sobol.h5", progress=False
    )
    sweep.run(*report.controller_study(), work / "controllers.h5", progress=False)
    with contextlib.redirect_stdout(io.StringIO()):  # its table is on the modes page
        code = main(["modes", str(NL4), "--plot", str(out / "modes_nl4.png")])
    prob = calibration.problem(read_measurement(RIG), (37.0, 41.0), calibration.DEFAULT_FIT)
    best = calibration.fit(prob, seed=0, generations=GENERATIONS, population=POPULATION)
    baseline = calibration.coulomb(
        prob, seed=0, generations=COULOMB_GENERATIONS, population=POPULATION
    )
    posterior = calibration.sample_posterior(prob, best, seed=0, steps=POSTERIOR_STEPS)
    envelope = calibration.predictive(prob, posterior, seed=0)
    calibration.write_fit(
        work / "rig.fit.h5",
        prob,
        best,
        baseline,
        RIG,
        posterior=posterior,
        envelope=envelope,
        seed=0,
    )
    drawing.plot_files(shapes, work, compare=True)
    studies = [work / f"{name}.h5" for name in ("map", "sobol", "controllers")]
    drawing.plot_files([shapes[0], *studies, work / "rig.fit.h5"], work)
    if code:
        raise RuntimeError(f"drillmc modes exited {code} while drawing the docs' figures")
    for png in work.glob("*.png"):
        png.replace(out / png.name.replace("rig.fit_", "rig_"))
    missing = [n for n in NAMES if not (out / f"{n}.png").exists()]
    if missing:
        raise RuntimeError(f"the docs' figures {missing} were not drawn")
    return [out / f"{n}.png" for n in NAMES]


def placeholders(out: Path) -> list[Path]:
    """A small labelled image for every figure of :data:`NAMES` (``DRILLMC_DOCS_FIGURES=off``)."""
    from matplotlib.figure import Figure  # noqa: PLC0415

    for name in NAMES:
        fig = Figure(figsize=(4, 1))
        fig.text(
            0.5,
            0.5,
            f"{name}: not drawn (DRILLMC_DOCS_FIGURES=off)",
            ha="center",
            va="center",
            fontsize=7,
        )
        fig.savefig(out / f"{name}.png", dpi=60)
    return [out / f"{n}.png" for n in NAMES]


def readme_figure(target: Path) -> None:
    """The README's figure: the 99 % envelope of bit speed, step against linear (Fig. 5), from
    the paper's study at :data:`SAMPLES` samples a shape, small (about 40 kB)."""
    import matplotlib  # noqa: PLC0415

    from drillmc import ensemble, plots, post, report  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as tmp:
        runs = []
        for shape in report.SHAPES:
            path = Path(tmp) / f"{shape}.h5"
            ensemble.run(report.paper_config(shape, SAMPLES), path, progress=False).close()
            post.post_file(path)
            runs.append(plots.Run.from_file(path))
        with matplotlib.rc_context(plots.RC):
            fig = plots.FIGURES["fig5_bit_speed_envelope"](runs)
        buffer = io.BytesIO()
        fig.savefig(buffer, dpi=90, format="png")
    target.write_bytes(buffer.getvalue())


def main() -> None:
    """Under mkdocs-gen-files: every figure into the site's ``figures/``."""
    import mkdocs_gen_files  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as tmp:
        off = os.environ.get("DRILLMC_DOCS_FIGURES", "on").lower() in ("off", "0", "no")
        for path in (placeholders if off else draw)(Path(tmp)):
            with mkdocs_gen_files.open(f"figures/{path.name}", "wb") as f:
                f.write(path.read_bytes())


if __name__ == "__main__":
    if sys.argv[1:2] != ["--readme"] or len(sys.argv) != 3:
        sys.exit("usage: python docs/gen/figures.py --readme docs/images/envelope.png")
    readme_figure(Path(sys.argv[2]))
elif __name__ == "<run_path>":  # run by mkdocs-gen-files
    main()
