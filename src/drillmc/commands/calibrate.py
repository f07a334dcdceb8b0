"""``drillmc calibrate``: a model fitted to a record, with its progress bar."""

from __future__ import annotations

import argparse
import sys
import time

from ..errors import ConfigError

#: ``drillmc calibrate``'s default --fit (drillmc.calibration.DEFAULT_FIT, not imported here so
#: that ``--help`` stays fast; a test keeps the two equal).
CALIBRATION_FIT = ("J_b", "k", "c", "c_b", "gamma_b", "T_sb1", "T_cb1")


def handle(args: argparse.Namespace) -> int:
    from .. import calibration  # noqa: PLC0415
    from ..config import check_seed  # noqa: PLC0415
    from ..measurement import read_measurement  # noqa: PLC0415
    from ..resources import reuse_freed_memory  # noqa: PLC0415

    base = None
    if args.model is not None:
        from ..config import load_config  # noqa: PLC0415

        base = load_config(args.model)
    if args.fit is None:
        names = calibration.default_names(base) if base is not None else CALIBRATION_FIT
    else:
        names = tuple(n.strip() for n in args.fit.split(",") if n.strip())
    bounds = _bounds(args.bounds, names)
    columns = _columns(args.columns)
    if args.steps is not None and args.steps < 3 * calibration.THIN:
        raise ConfigError(
            "--steps",
            f"{args.steps} steps keep no draw after the burn-in (a "
            f"third) thinned by {calibration.THIN}; give at least "
            f"{3 * calibration.THIN}",
        )
    if args.threads is not None:
        if args.threads < 1:
            raise ConfigError("--threads", f"{args.threads} is not a positive whole number")
        import numba  # noqa: PLC0415

        numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    seed = check_seed("--seed", args.seed)
    calibration.check_restarts(args.restarts)  # before any work
    output = args.output
    _check_output(args, calibration)
    record = read_measurement(args.data, columns=columns, speed_unit=args.speed_unit)
    reuse_freed_memory()  # each generation's arrays in the last one's memory
    if base is not None and not base.model.paper and base.model.top.inertia:
        kind = base.model.top.kind
        print(
            f"drillmc: note: {args.data.name} has no motor side; the model's {kind!r} top is "
            "run as a prescribed-speed top, at the record's top speed",
            file=sys.stderr,
        )
    prob = calibration.problem(
        record,
        tuple(args.window),
        names,
        base=base,
        bounds=bounds,
        columns=columns,
        speed_unit=args.speed_unit,
    )
    checked = None
    if args.validate is not None:  # refused before any fitting
        from .. import validation  # noqa: PLC0415

        checked = validation.problem(
            record,
            tuple(args.validate),
            prob,
            base=base,
            columns=columns,
            speed_unit=args.speed_unit,
        )
    steps = args.steps or calibration.STEPS
    calibration.check_fit_space(
        output, prob, posterior_steps=steps if args.posterior else None, validation=checked
    )
    started = time.perf_counter()
    best, baseline = _fit_with_progress(prob, seed, quiet=args.quiet, restarts=args.restarts)
    posterior = envelope = None
    if args.posterior:
        from tqdm import tqdm  # noqa: PLC0415

        with tqdm(total=steps, unit="step", desc="posterior", disable=args.quiet) as bar:
            posterior = calibration.sample_posterior(
                prob, best, seed=seed, steps=steps, progress=bar.update
            )
        envelope = calibration.predictive(prob, posterior, seed=seed)
    validated = validation.run(checked, best) if checked is not None else None
    calibration.write_fit(
        output,
        prob,
        best,
        baseline,
        args.data,
        posterior=posterior,
        envelope=envelope,
        seed=seed,
        replace=args.force,
        validation=validated,
    )
    if not args.quiet:
        _summary(output, time.perf_counter() - started, best, baseline, validated)
    return 0


def _check_output(args: argparse.Namespace, calibration) -> None:
    """The output and the posterior's library checked before any work: never over its record or
    its model, ``--force`` or not; an existing FIT.h5 only with ``--force``; emcee present."""
    from ..files import check_not_input  # noqa: PLC0415

    output = args.output
    check_not_input(
        [output, *([output.with_name(output.name + ".partial")] if output.name else [])],
        [args.data, args.model],
    )
    calibration.check_fit_output(output, force=args.force)  # as run's, before any work
    if args.posterior:
        try:
            import emcee  # noqa: F401, PLC0415
        except ImportError:
            needs = "needs emcee: pip install 'drillmc[calibrate]'"
            raise ConfigError("--posterior", needs) from None


def _summary(output, seconds: float, best, baseline, validated) -> None:
    """The line a fit ends with: the file, the time, the values and the costs."""
    values = ", ".join(f"{n} = {v:.4g}" for n, v in best.values.items())
    print(
        f"wrote {output} in {seconds:.0f} s: {values}; cost "
        f"{best.cost:.4g} (the best Coulomb-only model: {baseline.cost:.4g})"
        + (f"; validation cost {validated.cost:.4g}" if validated else ""),
        file=sys.stderr,
    )


def _bounds(items: list[str], names: tuple[str, ...]) -> dict[str, tuple[float, float]]:
    """``--bounds NAME=LO:HI`` (repeated), each of a fitted parameter, by name."""
    bounds = {}
    for item in items:
        name, _, span = item.partition("=")
        lo, _, hi = span.partition(":")
        try:
            bounds[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ConfigError("--bounds", f"{item!r} is not NAME=LO:HI (e.g. k=0.1:10)") from None
        if name.strip() not in names:
            raise ConfigError("--bounds", f"{name.strip()!r} is not among the fitted {names}")
    return bounds


def _columns(text: str | None) -> dict[str, str]:
    """``--columns SIGNAL=NAME,...``: the record's variable of each signal."""
    columns = {}
    for item in (text or "").split(","):
        if item.strip():
            key, sep, value = item.partition("=")
            if not sep:
                raise ConfigError("--columns", f"{item!r} is not SIGNAL=NAME")
            columns[key.strip()] = value.strip()
    return columns


def _fit_with_progress(prob, seed: int, *, quiet: bool, restarts: int = 1):
    """The fit and the constant-friction baseline, under one progress bar of candidates: its
    total the most both may run (:func:`drillmc.calibration.budget`), so the count never passes
    it; what a search stopped early or a polish converged left unused is taken off the total
    as each ends, so the count ends at the total."""
    from tqdm import tqdm  # noqa: PLC0415

    from .. import calibration  # noqa: PLC0415

    most = calibration.budget(prob, restarts=restarts)
    flat_most = calibration.coulomb_budget(prob)
    with tqdm(total=most + flat_most, unit="run", desc="calibrate", disable=quiet) as bar:
        best = calibration.fit(prob, seed=seed, progress=bar.update, restarts=restarts)
        bar.total = bar.n + flat_most
        bar.refresh()
        baseline = calibration.coulomb(prob, seed=seed, progress=bar.update)
        bar.total = bar.n
        bar.refresh()
    return best, baseline
