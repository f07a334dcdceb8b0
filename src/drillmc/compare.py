"""``drillmc compare FIT.h5 [FIT.h5 ...] -o CMP``: models calibrated on one record, side by
side, ranked on a window none of them was fitted on.

Every fit must be a validated fit file (``drillmc calibrate ... --validate T0 T1``) of the same
record (its SHA-256), the same fit window and the same validation window, else the comparison
is refused in one line before any work: it needs the same data, the same fit window and the
same window none was fitted on.

The table, one row a model: the model (the fit file, its string, top and law), the parameters
fitted and their count ``k``, the cost on the fit window (what the fit minimised, the root
attribute ``cost``), the cost on the validation window (``validate_cost``, the ranking: lower
first), and the information criteria of the likelihood the posterior uses
(:func:`drillmc.calibration.log_probability`): ``n`` independent Gaussian residuals
(:func:`drillmc.calibration.residual_count`, the fit file's ``residuals_n``) of one variance,
the best fit's cost ``J_best``; at the fit, normalisation kept,

    -2 log L = n (log(2 pi J_best) + 1)
    AIC = -2 log L + 2 k,    BIC = -2 log L + k log n

(:func:`criteria`). Then the figures of merit (:mod:`drillmc.merit`) of the record and of each
model, on the fit window and on the validation window, by one rule from the stored signals.

Every fit is verified (:func:`drillmc.verify.verify`: its datasets' and attributes' CRC32s,
its record, its validation recomputed) before anything of it is used; a fit written before its
attributes had CRC32s is refused (its ``cost`` could not be trusted).

Written, under the lock of ``CMP.h5`` taken before anything is written (:mod:`drillmc.lock`):
the figures ``CMP.cycles.png``, ``CMP.signals.png``, ``CMP.ranking.png``, then ``CMP.h5`` (an
analysis file, :func:`drillmc.sidecar.write_sidecar`) and, last, ``CMP.md``, each whole and
renamed into place (a comparison killed before its end leaves no ``CMP.md``). Each names its
sources, the fit files, by path and SHA-256.

**The same comparison** is the same set of fits by content, their SHA-256 digests in any order
(:func:`identity`), wherever the files are. The name rule holds for every file it writes: at
any of its names only compare's own file of the same comparison is replaced (``CMP.h5`` naming
the same digests, ``CMP.md`` whose first line is :data:`MARKER` of the same identity, a figure
whose metadata carry :data:`FIGURE_MARKER` of it); anything else there (the user's own
``CMP.cycles.png``, another comparison, a link) is refused in one line before any work, as an
analysis file's name rule refuses (compare has no ``--force``).
"""

from __future__ import annotations

import math
import os
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import merit
from .calibration import WEIGHTS_090, describe_weights
from .errors import ConfigError, StoreError
from .files import file_kind, is_regular, mode_at, sha256
from .progress import Progress, given, reporting
from .sidecar import Sidecar, text_list
from .sidecar import check_sources as check_sources  # where it was: info/verify of a CMP.h5
from .validation import is_validated, stored

KIND = "compare"
#: The first line of a ``CMP.md``, naming the comparison (:func:`identity`) and its fits: an
#: existing ``CMP.md`` is replaced only if it begins so, with the same identity.
MARKER = "<!-- drillmc compare of: {sources}; identity {identity} -->"
#: What a comparison's figure carries in its metadata (PNG ``Description``, PDF ``Subject``,
#: SVG ``Description``): an existing figure is replaced only if it carries it, of the same
#: comparison.
FIGURE_MARKER = "drillmc compare {identity}"
#: The metadata key of :data:`FIGURE_MARKER`, by format.
FIGURE_KEYS = {"png": "Description", "pdf": "Subject", "svg": "Description"}
#: A file at a figure's name larger than this is not looked into (not a figure of ours).
FIGURE_BYTES = 64 << 20
#: The comparison's figures: ``CMP.<name>.<format>``.
FIGURES = ("cycles", "signals", "ranking")
#: The windows the figures of merit are given on: fit file groups, and their names.
WINDOWS = {"fit": "", "validate": "validate/"}


@dataclass(frozen=True)
class Entry:
    """One model of the comparison: a validated fit file, read and checked."""

    path: Path
    digest: str
    """The fit file's SHA-256."""
    sidecar: Sidecar
    """The fit file, read whole."""

    @property
    def attrs(self) -> dict:
        return self.sidecar.attrs

    @property
    def label(self) -> str:
        return self.path.name.removesuffix(".h5").removesuffix(".fit")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(str(self.attrs["fitted"]).split(","))

    @property
    def k(self) -> int:
        return len(self.names)

    @property
    def cost(self) -> float:
        return float(self.attrs["cost"])

    @property
    def validate_cost(self) -> float:
        return float(self.attrs["validate_cost"])

    @property
    def cost_as_validated(self) -> float:
        """The cost on the fit window by the validation's rule (:func:`drillmc.validation.
        score`: from the stored ``/data`` and ``/fit``, the filter over the window alone), the
        like-for-like counterpart of :attr:`validate_cost`."""
        from .validation import score, weights_of  # noqa: PLC0415

        record, w, T = stored(self.sidecar.data, "")
        return float(score(record, w, T, weights_of(self.attrs))[0].total[0])

    @property
    def n(self) -> int:
        return int(self.attrs["residuals_n"])

    @property
    def model(self) -> str:
        """The model in words, from its fitted configuration."""
        import tomllib  # noqa: PLC0415

        from .laws import PAPER_LAW  # noqa: PLC0415
        from .tops import PRESCRIBED  # noqa: PLC0415

        raw = tomllib.loads(str(self.attrs["config"]))
        string, top, bit = (raw.get(s, {}) for s in ("string", "top", "bit"))
        if not (string or top or bit):
            return f"1 inertia (the paper's), top {PRESCRIBED.kind}, {PAPER_LAW.name}"
        n = len(string.get("J", [])) or string.get("n", 1)
        inertias = "1 inertia" if n == 1 else f"{n} inertias"
        return (
            f"{inertias}, top {top.get('kind', PRESCRIBED.kind)}, {bit.get('law', PAPER_LAW.name)}"
        )

    def merit(self, window: str) -> tuple[merit.Merit, merit.Merit]:
        """The figures of merit ``(record, model)`` on ``window`` (``"fit"``, ``"validate"``),
        from the stored signals."""
        record, w, T = stored(self.sidecar.data, WINDOWS[window])
        return (
            merit.figures(record.bit_speed, record.torque_on_bit, record.dt),
            merit.figures(w, T, record.dt),
        )


def criteria(cost: float, n: int, k: int) -> tuple[float, float, float]:
    """``(-2 log L, AIC, BIC)`` at the fit of the likelihood the posterior uses: ``n``
    independent Gaussian residuals of variance ``cost`` (the best fit's ``J_best``, whose
    weighted mean square they are), ``k`` fitted parameters."""
    if not (math.isfinite(cost) and cost > 0.0 and n > 0):
        return math.nan, math.nan, math.nan
    m2ll = n * (math.log(2.0 * math.pi * cost) + 1.0)
    return m2ll, m2ll + 2.0 * k, m2ll + k * math.log(n)


def outputs(stem: str | Path) -> dict[str, Path]:
    """The files a comparison of ``stem`` ``CMP`` writes, by role (a ``.md`` or ``.h5`` ending of
    ``CMP`` is dropped), for ``fmt`` PNG figures.

    Raises
    ------
    ConfigError
        Keyed ``stem``: ``CMP`` names no file (empty, ``.``, ``..``, a directory's ``/``).
    """
    text = str(stem)
    stem = Path(stem)
    if not text or text.endswith(os.sep) or stem.name in ("", ".", ".."):
        raise ConfigError(
            "stem",
            f"{text!r} is not a name for the comparison's files ({{stem}} CMP "
            "writes CMP.md, CMP.h5 and CMP.<figure>.png)",
            refers=("stem",),
        )
    if stem.suffix in (".md", ".h5"):
        stem = stem.with_suffix("")
    return {"md": stem.with_name(stem.name + ".md"), "h5": stem.with_name(stem.name + ".h5")}


def figure_path(stem: str | Path, name: str, fmt: str) -> Path:
    base = outputs(stem)["md"].with_suffix("")
    return base.with_name(f"{base.name}.{name}.{fmt}")


def read(paths: Sequence[str | Path]) -> list[Entry]:
    """The fit files ``paths``, each read whole and verified (:func:`drillmc.verify.verify`:
    every dataset's and attribute's CRC32, its record's bytes if the record is there, its
    validation recomputed), and checked against each other.

    Raises
    ------
    StoreError
        A file is not a fit file, is damaged or stale, or was written before its attributes
        had CRC32s.
    ConfigError
        Keyed ``FIT``: a fit without a validation, the same file twice, or fits of different
        records, fit windows or validation windows.
    """
    from .sidecar import is_analysis_file, read_sidecar  # noqa: PLC0415
    from .verify import verify_or_raise  # noqa: PLC0415

    entries = []
    for path in map(Path, paths):
        if not is_regular(path):
            raise StoreError(f"{str(path)!r} is not a FIT.h5 (no regular file there)")
        hint = "; drillmc compare takes FIT.h5 files of `drillmc calibrate {validate_window}`"
        if not is_analysis_file(path):
            raise StoreError(
                f"{str(path)!r} is not a drillmc analysis file{hint}", refers=("validate_window",)
            )
        try:
            sidecar = read_sidecar(path, "fit")
        except StoreError as exc:
            raise StoreError(
                f"{exc.message}{'' if 'damaged' in exc.message else hint}",
                refers=(*exc.refers, "validate_window"),
            ) from None
        if not sidecar.sealed:
            raise StoreError(
                f"{str(path)!r} was written before a fit's attributes had CRC32s "
                "(its cost is not covered); calibrate it again to compare "
                "it"
            )
        if not is_validated(sidecar):
            raise ConfigError(
                "FIT",
                f"{str(path)!r} has no validation; calibrate it again with "
                "{validate_window} T0 T1 (a window none of the fits saw)",
                refers=("validate_window",),
            )
        verify_or_raise(path)  # before anything of it is used
        entries.append(Entry(path, sha256(path), sidecar))
    _check_alike(entries)
    return entries


def _check_alike(entries: list[Entry]) -> None:
    """The same data, the same fit window, the same validation window, the same cost, each file
    once."""
    first = entries[0]

    def window(e: Entry, key: str) -> str:
        t0, t1 = (float(t) for t in e.attrs[key])
        return f"[{t0:g}, {t1:g}] s"

    for e in entries[1:]:
        if e.digest == first.digest:
            raise ConfigError("FIT", f"{str(e.path)!r} and {str(first.path)!r} are the same fit")
        if e.attrs["source_digest"] != first.attrs["source_digest"]:
            raise ConfigError(
                "FIT",
                f"{str(e.path)!r} was fitted to another record than "
                f"{str(first.path)!r} ({e.attrs.get('source')} against "
                f"{first.attrs.get('source')}: their SHA-256 differ); compare "
                "fits of the same data",
            )
        for key, what in (("window", "fit window"), ("validate_window", "validation window")):
            if not np.array_equal(e.attrs[key], first.attrs[key]):
                raise ConfigError(
                    "FIT",
                    f"{str(e.path)!r} has the {what} {window(e, key)}, "
                    f"{str(first.path)!r} {window(first, key)}; compare fits of "
                    f"the same {what}",
                )
        theirs, mine = (
            x.attrs.get("cost_weights", describe_weights(WEIGHTS_090)) for x in (e, first)
        )  # drillmc 0.9.0's fits: its cost's weights
        if theirs != mine:
            raise ConfigError(
                "FIT",
                f"{str(e.path)!r} was fitted by another cost than "
                f"{str(first.path)!r} (weights {theirs} against {mine}); compare "
                "fits of the same cost (refit them with one drillmc)",
            )
        for group in WINDOWS.values():  # the same samples (a record cut otherwise)
            for name in ("time", "bit_speed", "torque_on_bit", "top_speed"):
                key = f"{group}data/{name}"
                if not np.array_equal(e.sidecar.data[key], first.sidecar.data[key]):
                    raise ConfigError(
                        "FIT",
                        f"{str(e.path)!r} and {str(first.path)!r} hold "
                        f"different /{key}; compare fits of the same data",
                    )


def identity(entries: list[Entry]) -> str:
    """The comparison's identity: the SHA-256 of its fits' digests, sorted (the same fits in
    any order, from anywhere, are the same comparison)."""
    return sha256_text(",".join(sorted(e.digest for e in entries)))


def check_outputs(stem: str | Path, entries: list[Entry], fmt: str = "png") -> None:
    """Every check the writing can fail before any work, by the name rule (see the module):
    at each name it writes (``CMP.h5``, ``CMP.md``, the figures) nothing, or compare's own file
    of the same comparison (a regular file, not a link); every name's ``.partial`` and the
    lock's can be drillmc's own; none is one of the fits.

    Raises
    ------
    StoreError
        One line naming the file and what is wrong.
    """
    from .files import check_not_input  # noqa: PLC0415
    from .lock import check_lock_name  # noqa: PLC0415
    from .store import check_writable  # noqa: PLC0415

    files = outputs(stem)
    figures = [figure_path(stem, name, fmt) for name in FIGURES]
    mine = identity(entries)
    digests = sorted(e.digest for e in entries)
    check_not_input([files["h5"], files["md"], *figures], [e.path for e in entries])
    checks = [
        (files["h5"], "comparison file", lambda p: _h5_digests(p) == digests),
        (files["md"], "table", lambda p: _md_identity(p) == mine),
    ]
    checks += [(f, "figure", lambda p: _figure_marked(p, mine)) for f in figures]
    rule = (
        "compare replaces only its own files of the same fits (as an analysis replaces only "
        "an earlier analysis of the same kind and source); move it away (or give {stem} "
        "another name)"
    )
    for path, role, ours in checks:
        check_writable(path, force=True)  # a name the file system holds, a directory
        check_writable(path.with_name(path.name + ".partial"), force=True)
        mode = mode_at(path)
        if mode is None:
            continue
        if not stat.S_ISREG(mode):
            raise StoreError(
                f"cannot write the {role} {str(path)!r}: it is {file_kind(mode)}, "
                f"not a regular file; {rule}",
                refers=("stem",),
            )
        if not ours(path):
            raise StoreError(
                f"cannot write the {role} {str(path)!r}: it is not drillmc "
                f"compare's own {role} of this comparison (of "
                f"{source_name(entries)!r}, by the fits' SHA-256), and {rule}",
                refers=("stem",),
            )
    check_lock_name(files["h5"])


def source_name(entries: list[Entry]) -> str:
    """The comparison's ``source``, for reading only: its fit files' names, in order,
    comma-separated (the files themselves are the attributes ``sources``, ``source_paths``,
    ``source_digests``: arrays)."""
    return ",".join(e.path.name for e in entries)


def _h5_digests(path: Path) -> list[str] | None:
    """The fits' digests, sorted, of the comparison file ``path`` (``None``: not one)."""
    import h5py  # noqa: PLC0415

    from .files import H5_ERRORS  # noqa: PLC0415

    try:
        with h5py.File(path, "r", locking=False) as f:
            if f.attrs.get("drillmc_kind") not in (KIND, KIND.encode()):
                return None
            return sorted(text_list(f.attrs["source_digests"]))
    except H5_ERRORS:
        return None


def _md_identity(md: Path) -> str | None:
    """The identity a ``CMP.md``'s first line names (``None``: not a comparison's table)."""
    try:
        with open(md, encoding="utf-8") as f:
            first = f.readline(4096).strip()
    except (OSError, UnicodeDecodeError):
        return None
    head = MARKER.partition("{sources}")[0]
    middle, _, tail = MARKER.partition("{sources}")[2].partition("{identity}")
    if not (first.startswith(head) and first.endswith(tail) and middle in first):
        return None
    return first[: len(first) - len(tail)].rpartition(middle)[2]


def _figure_marked(path: Path, mine: str) -> bool:
    """Whether the figure at ``path`` carries :data:`FIGURE_MARKER` of comparison ``mine``."""
    try:
        if os.stat(path).st_size > FIGURE_BYTES:
            return False
        with open(path, "rb") as f:
            return FIGURE_MARKER.format(identity=mine).encode() in f.read()
    except OSError:
        return False


@dataclass(frozen=True)
class Row:
    """One model's line of the table."""

    entry: Entry
    m2ll: float
    aic: float
    bic: float
    rank: int
    merit: dict[str, tuple[merit.Merit, merit.Merit]]
    """By window: (record, model)."""


def table(entries: list[Entry]) -> list[Row]:
    """The comparison's rows, in the order of ``entries``, each with its rank on the
    validation cost (1: the lowest)."""

    def cost(i: int) -> float:  # a model whose validation run failed ranks last
        value = entries[i].validate_cost
        return value if math.isfinite(value) else math.inf

    order = sorted(range(len(entries)), key=cost)
    ranks = {i: r + 1 for r, i in enumerate(order)}
    rows = []
    for i, e in enumerate(entries):
        m2ll, aic, bic = criteria(e.cost, e.n, e.k)
        rows.append(Row(e, m2ll, aic, bic, ranks[i], {w: e.merit(w) for w in WINDOWS}))
    return rows


def _number(value: float, digits: int = 4) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}g}"


def markdown(rows: list[Row], figures: list[Path]) -> str:
    """``CMP.md``: the ranking table, the figures of merit, the sources."""
    first = rows[0].entry.attrs
    (f0, f1), (v0, v1) = ((float(t) for t in first[k]) for k in ("window", "validate_window"))
    ranked = sorted(rows, key=lambda r: r.rank)
    best_bic = min((r.bic for r in rows if math.isfinite(r.bic)), default=math.nan)
    entries = [r.entry for r in rows]
    lines = [
        MARKER.format(identity=identity(entries), sources=source_name(entries)),
        "",
        "# Which model is the record? drillmc compare",
        "",
        f"Record {first.get('source')} (SHA-256 {first['source_digest']}); fit window "
        f"{f0:g}-{f1:g} s, validation window {v0:g}-{v1:g} s (no model was fitted on "
        f"it). **Ranked by the cost on the validation window**, lowest first. "
        f"`-2 log L = n (log(2 pi J_best) + 1)` with n = {rows[0].entry.n} independent "
        "residuals of the fit window and `J_best` its cost; AIC = -2 log L + 2k, BIC = "
        "-2 log L + k log n (lower is better; differences matter, not values). The fit "
        "window's cost *as validated* is its cost by the validation's rule (the 10 Hz "
        "filter over the window's stored signals alone, not from the run's start): the "
        "like-for-like counterpart of the validation window's.",
        "",
        "| rank | model | fitted parameters | k | cost, fit window (minimised) | cost, fit "
        "window (as validated) | cost, validation window | -2 log L | AIC | BIC | BIC - "
        "best |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in ranked:
        e = r.entry
        lines.append(
            f"| {r.rank} | {e.label} ({e.model}) | {', '.join(e.names)} | {e.k} | "
            f"{_number(e.cost)} | {_number(e.cost_as_validated)} | "
            f"{_number(e.validate_cost)} | {_number(r.m2ll, 5)} | "
            f"{_number(r.aic, 5)} | {_number(r.bic, 5)} | "
            f"{_number(r.bic - best_bic, 3)} |"
        )
    heads = list(merit.FIGURES)
    for window, title in (
        ("validate", f"validation window {v0:g}-{v1:g} s"),
        ("fit", f"fit window {f0:g}-{f1:g} s"),
    ):
        lines += [
            "",
            f"Figures of merit on the {title} (10 Hz low-pass; stuck below 0.3 "
            "rad/s; drillmc.merit):",
            "",
            "| | " + " | ".join(f"{h} [{merit.FIGURES[h][0]}]" for h in heads) + " |",
            "|---|" + "---|" * len(heads),
        ]
        record = ranked[0].merit[window][0].as_dict()
        lines.append("| record | " + " | ".join(_number(record[h]) for h in heads) + " |")
        for r in ranked:
            values = r.merit[window][1].as_dict()
            lines.append(
                f"| {r.entry.label} | " + " | ".join(_number(values[h]) for h in heads) + " |"
            )
    lines += ["", "Sources:", ""]
    for r in rows:  # with each search's budget spent, for the reader to judge it alike
        a = r.entry.attrs
        per = (
            f" of {int(a['population'])} ({a['population'] / r.entry.k:.3g} a parameter, "
            f"{a['start_design']} start)"
            if "population" in a
            else ""
        )
        lines.append(
            f"- `{r.entry.path.resolve()}` (SHA-256 {r.entry.digest}): "
            f"{int(a['generations'])} generations{per}, {int(a['evaluations']):,} "
            f"candidates, seed {a['seed']}"
        )
    lines += ["", "Figures: " + ", ".join(f"`{f.name}`" for f in figures), ""]
    return "\n".join(lines)


def variables(rows: list[Row]) -> dict:
    """``CMP.h5``'s datasets (:class:`drillmc.sidecar.Variable`), one entry a model."""
    from .sidecar import Variable  # noqa: PLC0415

    m = ("model",)
    out = {
        "model": Variable(m, np.arange(len(rows)), "1", "model (the order of the fits given)"),
        "label": Variable(m, np.array([r.entry.label for r in rows]), "1", "fit file's name"),
        "description": Variable(m, np.array([r.entry.model for r in rows]), "1", "the model"),
        "source_path": Variable(
            m, np.array([str(r.entry.path.resolve()) for r in rows]), "1", "the fit file's path"
        ),
        "source_sha256": Variable(
            m, np.array([r.entry.digest for r in rows]), "1", "the fit file's SHA-256"
        ),
        "fitted": Variable(
            m, np.array([",".join(r.entry.names) for r in rows]), "1", "the parameters fitted"
        ),
        "k": Variable(m, np.array([r.entry.k for r in rows]), "1", "parameters fitted"),
        "cost_fit": Variable(
            m, np.array([r.entry.cost for r in rows]), "1", "cost on the fit window (J_best)"
        ),
        "cost_fit_as_validated": Variable(
            m,
            np.array([r.entry.cost_as_validated for r in rows]),
            "1",
            "cost on the fit window by the validation's rule (from the stored signals)",
        ),
        "cost_validate": Variable(
            m,
            np.array([r.entry.validate_cost for r in rows]),
            "1",
            "cost on the validation window",
        ),
        "minus_2_log_likelihood": Variable(
            m, np.array([r.m2ll for r in rows]), "1", "n (log(2 pi J_best) + 1)"
        ),
        "aic": Variable(m, np.array([r.aic for r in rows]), "1", "-2 log L + 2 k"),
        "bic": Variable(m, np.array([r.bic for r in rows]), "1", "-2 log L + k log n"),
        "generations": Variable(
            m,
            np.array([int(r.entry.attrs["generations"]) for r in rows]),
            "1",
            "generations of the fit's search",
        ),
        "evaluations": Variable(
            m,
            np.array([int(r.entry.attrs["evaluations"]) for r in rows]),
            "1",
            "candidates the fit's search evaluated",
        ),
        "population": Variable(
            m,
            np.array([int(r.entry.attrs.get("population", 0)) for r in rows]),
            "1",
            "candidates a generation of the fit's search (0: not stored, a fit before 0.9.0)",
        ),
        "rank": Variable(
            m,
            np.array([r.rank for r in rows]),
            "1",
            "rank by the cost on the validation window (1: lowest)",
        ),
    }
    for window in WINDOWS:
        for name, (units, long_name) in merit.FIGURES.items():
            out[f"record/{window}/{name}"] = Variable(
                (),
                np.float64(rows[0].merit[window][0].as_dict()[name]),
                units,
                f"record, {window} window: {long_name}",
            )
            out[f"merit/{window}/{name}"] = Variable(
                m,
                np.array([r.merit[window][1].as_dict()[name] for r in rows]),
                units,
                f"model, {window} window: {long_name}",
            )
    return out


def compare(
    paths: Sequence[str | Path],
    stem: str | Path,
    *,
    fmt: str = "png",
    progress: Progress | None = None,
) -> dict[str, Path]:
    """Compare the fit files ``paths`` into ``CMP.md``, ``CMP.h5`` and the figures (see the
    module); returns the files written by role (``md``, ``h5``, and each figure's name).

    Parameters
    ----------
    progress
        Told of the steps once every check has passed (:mod:`drillmc.progress`): one piece of
        work of ``len(FIGURES) + 3`` steps (the table, each figure, ``CMP.h5``, ``CMP.md``), a
        step a count. ``None`` (or ``False``): no reports.

    Raises
    ------
    DrillmcError
        One line: a file is not a validated fit, the fits differ in their data or windows, an
        output cannot be written; nothing is written then.
    TypeError
        ``progress=True`` (drillmc 0.9's bar of its own; the library draws none).
    """
    import h5py  # noqa: PLC0415
    import matplotlib  # noqa: PLC0415  (rc settings only)

    from . import plots  # noqa: PLC0415
    from .lock import Lock  # noqa: PLC0415
    from .sidecar import replace_whole, write_sidecar  # noqa: PLC0415

    progress = given(progress)
    if fmt not in plots.FORMATS:
        raise ConfigError("fmt", f"{fmt!r}; choose one of {', '.join(plots.FORMATS)}")
    if not paths:
        raise ConfigError("FIT", "give at least one fit file")
    files = outputs(stem)
    entries = read(paths)  # every refusal before any work
    check_outputs(stem, entries, fmt)
    mine = identity(entries)
    with Lock.acquire(files["h5"]):  # before anything is written, as a run's
        check_outputs(stem, entries, fmt)  # again: it cannot change now
        with reporting(progress, len(FIGURES) + 3) as advance:
            rows = table(entries)
            advance(1)
            written: dict[str, Path] = {}
            marker = {FIGURE_KEYS[fmt]: FIGURE_MARKER.format(identity=mine)}
            with matplotlib.rc_context(plots.RC):
                for name, draw in (
                    ("cycles", plots.comparison_cycles),
                    ("signals", plots.comparison_signals),
                    ("ranking", plots.comparison_ranking),
                ):
                    target = figure_path(stem, name, fmt)
                    plots.save(draw(rows), target, fmt, metadata=marker)
                    written[name] = target
                    advance(1)
            first = entries[0].attrs
            strings = h5py.string_dtype()
            attrs = {
                "title": "drillmc comparison of calibrated models",
                "sources": np.array([e.path.name for e in entries], dtype=strings),
                "source_paths": np.array([str(e.path.resolve()) for e in entries], dtype=strings),
                "source_digests": np.array([e.digest for e in entries], dtype=strings),
                "record": str(first.get("source_path", "")),
                "record_digest": str(first["source_digest"]),
                "window": np.asarray(first["window"], float),
                "validate_window": np.asarray(first["validate_window"], float),
                "residuals_n": entries[0].n,
                "criterion": "AIC = -2 log L + 2 k and BIC = -2 log L + k log n, with -2 log L "
                "= n (log(2 pi J_best) + 1): n independent Gaussian residuals of variance "
                "J_best, the best fit's cost (calibration.log_probability's likelihood, "
                "normalised)",
                "ranking": "by the cost on the validation window, lowest first",
            }
            # the comparison's own identity (source_digest): its fits' digests, in any order
            written["h5"] = write_sidecar(
                files["h5"],
                KIND,
                source_name(entries),
                mine,
                variables(rows),
                attrs,
                replace=True,
                locked=True,
            )
            advance(1)
            text = markdown(rows, [written[n] for n in FIGURES])
            replace_whole(files["md"], text.encode())
            written["md"] = files["md"]
            advance(1)
    return written


def sha256_text(text: str) -> str:
    import hashlib  # noqa: PLC0415

    return hashlib.sha256(text.encode()).hexdigest()
