"""``drillmc verify``: is a file what it says it is, every byte of it?

The check an analyst runs on a file copied off a cluster. For a result file (``OUT.h5``, or an
interrupted ``OUT.h5.partial``): its structure against its own stored configuration
(:func:`drillmc.store.check_layout`), every recorded block read back and its CRC32 recomputed,
and its parameters against those its configuration's seed gives. For an analysis file
(``OUT.post.h5``): its own CRC32, that its source is beside it and is still the result it was
computed from, and then the source, as above.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import checksums
from .errors import DrillmcError, StoreError
from .files import H5_ERRORS, reason
from .progress import Progress, counted, given, reporting
from .sidecar import check_sidecar_source, is_analysis_file, read_sidecar
from .store import Chunks, Result, block_slice, open_result, output_times, summary_crc32
from .store.layout import trajectory_names


@dataclass
class Report:
    """What :func:`verify` checked, and every problem found (empty: the file is sound)."""

    path: Path
    checked: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def verify(path: str | Path, *, progress: Progress | None = None) -> Report:
    """Verify a result or analysis file (see the module).

    Parameters
    ----------
    path
        The file.
    progress
        Told of the blocks as they are read back (:mod:`drillmc.progress`): one piece of work
        of the result's blocks (an analysis file's: its source's), a block a count, whether
        recorded or not. ``None`` (or ``False``): no reports.

    Returns
    -------
    Report
        ``problems`` lists what is wrong where, one phrase each.

    Raises
    ------
    StoreError
        The file cannot be opened as a drillmc file at all (missing, not HDF5, structurally
        damaged): one line.
    TypeError
        ``progress=True`` (drillmc 0.9's bar of its own; the library draws none).
    """
    progress = given(progress)
    path = Path(path)
    report = Report(path)
    if is_analysis_file(path):
        sidecar = read_sidecar(path)
        report.checked.append(
            f"{sidecar.kind} analysis, each of its attributes and datasets matches its CRC32"
            if sidecar.sealed
            else f"{sidecar.kind} analysis, its datasets match their "
            "CRC32 (written before its attributes had CRC32s: its attributes are not "
            "covered)"
        )
        try:
            report.checked.append(check_sidecar_source(sidecar))
            if sidecar.kind == "fit":
                from .validation import check  # noqa: PLC0415

                checked, problems = check(sidecar)
                report.checked += checked
                report.problems += [f"{path.name}: {p}" for p in problems]
            elif sidecar.kind != "compare":  # a result's analysis: then the result
                with open_result(sidecar.source) as result:
                    _verify_result(result, report, progress)
        except DrillmcError as exc:
            report.problems.append(str(exc))
        return report
    with open_result(path) as result:
        _verify_result(result, report, progress)
    return report


def _verify_result(result: Result, report: Report, progress: Progress | None) -> None:
    from .sampling import parameter_matrix  # noqa: PLC0415  (scipy only when verifying)

    f = result._file  # noqa: SLF001  (the raw layout: chunks and progress records)
    config = result.config
    n, block = result.n_samples, config.chunk_samples
    done = f["progress/block_done"][:]
    recorded = f["progress/block_crc32"][:]
    trajectories = [f[name] for name in trajectory_names(config)]
    summaries = [f["summary"][field.name] for field in config.summaries]
    chunks = (
        Chunks([ds.chunks for ds in trajectories], trajectories[0].dtype, direct=True)
        if (trajectories)
        else None
    )
    where = result.path.name if result.path else "result"
    report.checked.append(
        f"structure agrees with its configuration ({n} samples x {len(result.time)} times)"
    )
    if checksums.KEY in f.attrs:  # open_result refused it if any item did not match
        report.checked.append(
            "every item no block covers (its axes, parameters, attributes) matches its CRC32"
        )
    else:
        report.checked.append(
            "its axes, parameters and attributes have no CRC32 (written "
            "before them): its axes are checked against its configuration"
        )
    axes = {"time": output_times(config), "sample": np.arange(n)}
    if "inertia" in f:
        axes["inertia"] = np.arange(config.model.n_inertias)
    wrong = [f"/{name}" for name, values in axes.items() if not np.array_equal(f[name][:], values)]
    if wrong:
        report.problems.append(
            f"{where}: {', '.join(wrong)} differ from what its configuration gives"
        )
    bad = []
    with reporting(progress, len(done)) as advance:
        for i in counted(range(len(done)), advance):
            if done[i] != 1:
                continue
            rows = block_slice(i, n, block)
            try:
                arrays = [ds[rows] for ds in trajectories + summaries]
            except H5_ERRORS as exc:
                bad.append(
                    f"block {i} (samples {rows.start}-{rows.stop - 1}) is unreadable "
                    f"({reason(exc)})"
                )
                continue
            k = len(trajectories)
            crc = summary_crc32(arrays[k:], chunks.crc32(arrays[:k]) if chunks is not None else 0)
            if crc != int(recorded[i]):
                bad.append(
                    f"block {i} (samples {rows.start}-{rows.stop - 1}) does not match its CRC32"
                )
    n_done = int((done == 1).sum())
    if bad:
        report.problems.extend(f"{where}: {b}" for b in bad)
    else:
        report.checked.append(f"{n_done} of {len(done)} blocks recorded, each matches its CRC32")
    if not result.complete:
        report.problems.append(f"{where}: incomplete ({n_done} of {len(done)} blocks written)")
    try:
        expected = parameter_matrix(config)
    except DrillmcError as exc:
        report.problems.append(f"{where}: its parameters cannot be sampled again ({exc})")
        return
    differ = [
        name
        for j, name in enumerate(config.matrix_names)
        if not np.array_equal(result.parameters[name], expected[:, j], equal_nan=True)
    ]
    if differ:
        report.problems.append(
            f"{where}: /parameters/{', '.join(differ)} differ from those "
            "its configuration's seed gives"
        )
    else:
        report.checked.append("parameters equal those its configuration's seed gives")


def verify_or_raise(path: str | Path, *, progress: Progress | None = None) -> Report:
    """:func:`verify`, raising one :class:`StoreError` that lists every problem."""
    report = verify(path, progress=progress)
    if not report.ok:
        shown = "; ".join(report.problems[:5])
        more = f"; and {len(report.problems) - 5} more" if len(report.problems) > 5 else ""
        raise StoreError(f"{str(path)!r} failed verification: {shown}{more}")
    return report
