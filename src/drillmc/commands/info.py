"""``drillmc info``: what a file holds."""

from __future__ import annotations

import argparse
import functools

from ..errors import DrillmcError
from .common import FLAGS, one_line


def handle(args: argparse.Namespace) -> int:
    from .. import post  # noqa: PLC0415
    from ..lock import writer_name  # noqa: PLC0415
    from ..sidecar import (  # noqa: PLC0415
        check_sidecar_source,
        is_analysis_file,
        read_sidecar,
        study_analysis,
    )
    from ..store import open_result, output_state  # noqa: PLC0415

    if is_analysis_file(args.file):
        sidecar = read_sidecar(args.file)
        print(
            f"file: {sidecar.path} ({sidecar.kind} analysis, written by drillmc "
            f"{sidecar.attrs.get('drillmc_version')})"
        )
        try:
            source = check_sidecar_source(sidecar)
        except DrillmcError as exc:
            source = f"refused: {one_line(exc)}"
        print(f"source: {sidecar.source} ({source})")
        if sidecar.kind == "fit":
            from ..validation import describe  # noqa: PLC0415

            # a fit written before sensors read the torque as the shaft's, ideally
            print(
                "sensors: "
                + str(
                    sidecar.attrs.get(
                        "sensors",
                        "torque: string (the shaft's just above the bit); instrument: none",
                    )
                )
            )
            for line in describe(sidecar):
                print(line)
        print("datasets: " + ", ".join(sorted(sidecar.data)))
        if sidecar.kind == "sweep" and "kind" in sidecar.data and not source.startswith("refused"):
            from .. import sweep  # noqa: PLC0415

            print()
            print(sweep.kinds_report(*sweep.load(sidecar.source)), end="")
        return 0
    state = output_state(args.file, analysis=functools.partial(study_analysis, names=FLAGS))
    if state.complete:
        status = "complete"
    else:
        status = f"incomplete: {state.samples_done} of {state.n_samples} samples written"
        if state.writer is not None:
            status += f", being written by {writer_name(state.writer)}"
    print(f"file: {state.file} ({status})")
    chunks = " x ".join(map(str, state.chunks)) if state.chunks else "none"
    if state.chunks is None:
        print(
            f"data: {state.n_samples} samples x {state.n_times} times, summary-only (no "
            "trajectories: output.trajectories = false)"
        )
    else:
        print(
            f"data: {state.n_samples} samples x {state.n_times} times, {state.dtype}, chunks "
            f"{chunks}, compression {state.compression or 'none'}"
        )
    if state.complete:
        with open_result(state.file) as result:
            print(f"post-processed: {post.status(result)}")
    print("configuration:")
    for line in _config_summary(state.config_text):
        print(f"  {line}")
    print(f"--resume would: {state.resume_action}")
    return 0


def _config_summary(text: str) -> list[str]:
    import tomllib  # noqa: PLC0415

    from ..laws import PAPER_LAW  # noqa: PLC0415
    from ..tops import PRESCRIBED  # noqa: PLC0415

    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return ["(unreadable)"]
    tr, sim = raw.get("transition", {}), raw.get("simulation", {})
    string, top, bit = (raw.get(s, {}) for s in ("string", "top", "bit"))
    model = f"the paper's (one inertia, a prescribed speed, {PAPER_LAW.name})"
    if string or top or bit:
        model = (
            f"{string.get('n', 1)} inertia(s), top {top.get('kind', PRESCRIBED.kind)}, "
            f"law {bit.get('law', PAPER_LAW.name)}"
        )
    lines = [
        f"model: {model}",
        f"transition: {tr.get('shape')} (step at {tr.get('step_at')})",
        f"time: t_end {sim.get('t_end')} s, dt {sim.get('dt')} s, output every "
        f"{sim.get('output_dt')} s; seed {sim.get('seed')}",
    ]
    fixed, random = [], []
    for name, value in raw.get("parameters", {}).items():
        if isinstance(value, dict):
            detail = ", ".join(f"{k}={v}" for k, v in value.items() if k != "distribution")
            random.append(f"{name} {value.get('distribution')}({detail})")
        else:
            fixed.append(f"{name}={value}")
    lines.append("fixed: " + ", ".join(fixed))
    lines += [f"random: {r}" for r in random] or ["random: none"]
    lines += _controller(top, raw.get("parameters", {}))
    study = raw.get("study")
    if isinstance(study, dict) and study.get("kind") == "sweep":
        keys, values = study.get("keys", []), study.get("values", [])
        axes = [f"{k} ({len(v)} values)" for k, v in zip(keys, values, strict=False)]
        lines.append(f"study: sweep over {' x '.join(axes)}")
    elif isinstance(study, dict):
        lines.append(f"study: {study.get('kind')}, n = {study.get('base_samples')} per matrix")
    drive = raw.get("drive")
    if isinstance(drive, dict) and drive.get("top_speed"):
        lines.append(
            f"drive: measured top speed from {drive['top_speed']} (record time "
            f"{drive.get('start', 0.0)} s at t = 0; stored in /drive); parameters.Omega "
            "is ignored"
        )
    if isinstance(drive, dict) and ("initial_bit_speed" in drive or "initial_twist" in drive):
        lines.append(
            f"initial state: bit speed {drive.get('initial_bit_speed', 0.0)} rad/s, "
            f"twist {drive.get('initial_twist', 0.0)} rad"
        )
    return lines


#: rad/s in one rpm.
RPM = 2.0 * 3.141592653589793 / 60.0


def _controller(top: dict, parameters: dict) -> list[str]:
    """A speed controller's gains, as a drilling engineer reads them too (kN m per rpm, kN m
    per revolution), and whether ``[top] tune`` chose them; none for a top without gains."""
    k_p, k_i = parameters.get("k_p"), parameters.get("k_i")
    if not isinstance(k_p, int | float) or not isinstance(k_i, int | float):
        return []
    how = top.get("tune")
    chosen = f", tuned {how!r} from the string" if how else ""
    return [
        f"controller: k_p = {k_p:.6g} N m s/rad ({k_p * RPM / 1e3:.4g} kN m/rpm), "
        f"k_i = {k_i:.6g} N m/rad ({k_i * 2.0 * 3.141592653589793 / 1e3:.4g} kN m/rev){chosen}"
    ]
