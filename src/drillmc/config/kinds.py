"""The parameter kinds: how one model parameter varies over the samples.

Each kind answers for itself what the sampler and the checks ask of a parameter (its range, its
centre, its inverse CDF, its TOML value), so that no caller asks which kind it is
(:class:`ParameterKind`). A number is :class:`Fixed`; a table names one of the others by its
``distribution`` (:data:`_DISTRIBUTIONS`), read by :func:`drillmc.config.parameters._parameter`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from ..errors import ConfigError


def _truncnorm(mean: float, std: float, lo: float, hi: float) -> dict[str, Any]:
    return {"distribution": "truncnorm", "mean": mean, "std": std, "support": [lo, hi]}


class ParameterKind(Protocol):
    """How one model parameter varies over the samples: what the sampler and the checks ask.

    :func:`~drillmc.sampling.parameter_matrix` builds a parameter's column as ``ppf(u)``, ``u``
    the column's own uniforms; the validation reads :attr:`bounds` and :attr:`sample_values`,
    ``--deterministic`` :meth:`centre`, and :meth:`Config.to_toml` :meth:`to_toml_value`.
    Values are in the parameter's own units (:data:`PARAMETER_UNITS`). :class:`Fixed`,
    :class:`TruncNormal`, :class:`Uniform` and :class:`Tabulated` are the configurable kinds.
    """

    @property
    def bounds(self) -> tuple[float, float]:
        """``(lo, hi)``: the smallest and the largest value a sample can take."""
        ...

    @property
    def is_random(self) -> bool:
        """Whether samples can take different values."""
        ...

    @property
    def sample_values(self) -> np.ndarray | None:
        """Each sample's value, when the configuration itself lists them (a parameter table),
        so that two such parameters are paired sample by sample; ``None`` otherwise."""
        ...

    def centre(self) -> float:
        """The one value ``deterministic`` (:func:`drillmc.load_config`'s) gives the parameter.

        Raises
        ------
        ConfigError
            Keyed ``deterministic``, when the kind has no centre (a table).
        """
        ...

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The inverse CDF: each sample's value from its uniform ``u`` on [0, 1), float64."""
        ...

    def to_toml_value(self) -> Any:
        """The parameter as its value in the TOML file (a number or an inline table)."""
        ...


@dataclass(frozen=True)
class Fixed:
    """A parameter with one value in every sample."""

    value: float

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.value, self.value)

    is_random: ClassVar[bool] = False
    sample_values: ClassVar[None] = None  # drawn, not tabulated

    def centre(self) -> float:
        return self.value

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """``value`` for every sample; ``u`` gives only their number."""
        return np.full(np.shape(u), self.value)

    def to_toml_value(self) -> Any:
        return self.value


@dataclass(frozen=True)
class TruncNormal:
    """A normal distribution (``mean``, ``std``) truncated to ``[lo, hi]``."""

    distribution: ClassVar[str] = "truncnorm"
    fields: ClassVar[tuple[str, ...]] = ("distribution", "mean", "std", "support")

    mean: float
    std: float
    lo: float
    hi: float

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.lo, self.hi)

    is_random: ClassVar[bool] = True
    sample_values: ClassVar[None] = None  # drawn, not tabulated

    def centre(self) -> float:
        """The mean of the untruncated normal (the configured ``mean``)."""
        return self.mean

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The exact inverse CDF of the truncated normal, ``u`` on [0, 1).

        ``mean + std * ndtri(Phi(a) + (Phi(b) - Phi(a)) u)``, ``a, b`` the support in standard
        deviations from the mean, clipped to ``[a, b]`` against rounding; worked in the lower
        tail, where ``ndtr`` keeps its relative precision.
        """
        from scipy.special import ndtr, ndtri  # noqa: PLC0415  (0.14 s; not for `drillmc info`)

        a = (self.lo - self.mean) / self.std
        b = (self.hi - self.mean) / self.std
        # Flip a support that lies above the mean (a validated one contains its mean).
        flip = a > 0
        if flip:
            a, b = -b, -a
        lo_cdf, hi_cdf = ndtr(a), ndtr(b)
        z = ndtri(lo_cdf + (hi_cdf - lo_cdf) * u)
        z = np.clip(z, a, b)
        if flip:
            z = -z
        return self.mean + self.std * z

    def to_toml_value(self) -> Any:
        return _truncnorm(self.mean, self.std, self.lo, self.hi)


@dataclass(frozen=True)
class Uniform:
    """A uniform distribution on ``[lo, hi]``."""

    distribution: ClassVar[str] = "uniform"
    fields: ClassVar[tuple[str, ...]] = ("distribution", "support")

    lo: float
    hi: float

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.lo, self.hi)

    is_random: ClassVar[bool] = True
    sample_values: ClassVar[None] = None  # drawn, not tabulated

    def centre(self) -> float:
        """The midpoint of the support."""
        return 0.5 * (self.lo + self.hi)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """``lo + (hi - lo) u``."""
        return self.lo + (self.hi - self.lo) * u

    def to_toml_value(self) -> Any:
        return {"distribution": self.distribution, "support": [self.lo, self.hi]}


@dataclass(frozen=True, eq=False)
class Tabulated:
    """One value per sample, from a column of a CSV parameter table.

    ``values`` are read from the table once, when the configuration is first loaded; a result
    file stores them (``/parameters/<name>``) and is read back with them
    (:func:`config_from_dict`'s ``table_values``), so ``file`` (the table's resolved absolute
    path) and ``digest`` (the SHA-256 of its bytes as read, ``sha256`` in TOML) are only the
    table's provenance.
    """

    distribution: ClassVar[str] = "table"
    fields: ClassVar[tuple[str, ...]] = ("distribution", "file")
    #: Keys a table may give beside :attr:`fields`.
    optional: ClassVar[tuple[str, ...]] = ("sha256",)

    values: np.ndarray
    file: str
    digest: str = ""

    @property
    def bounds(self) -> tuple[float, float]:
        return (float(self.values.min()), float(self.values.max()))

    @property
    def is_random(self) -> bool:
        return True

    @property
    def sample_values(self) -> np.ndarray | None:
        return self.values

    def centre(self) -> float:
        raise ConfigError(
            "deterministic",
            "cannot be combined with a parameter table ({parameter_table})",
            refers=("parameter_table",),
        )

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The table's values in sample order (row ``i`` is sample ``i``), not drawn through
        ``u``, which gives only the number of samples: the table's rows."""
        if np.shape(u) != self.values.shape:
            raise ValueError(
                f"{np.shape(u)} uniforms asked of a table of {len(self.values)} rows; a "
                "tabulated run has one sample per row"
            )
        return self.values.copy()

    def to_toml_value(self) -> Any:
        return {"distribution": self.distribution, "file": self.file} | (
            {"sha256": self.digest} if self.digest else {}
        )

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Tabulated)
            and self.file == other.file
            and self.digest == other.digest
            and np.array_equal(self.values, other.values)
        )


#: The kinds a configuration can give a parameter; a number is :class:`Fixed`, a table names
#: one of the others by its ``distribution``.
Parameter = Fixed | TruncNormal | Uniform | Tabulated

#: The random kinds by their ``distribution`` key.
_DISTRIBUTIONS: dict[str, type[TruncNormal] | type[Uniform] | type[Tabulated]] = {
    kind.distribution: kind for kind in (TruncNormal, Uniform, Tabulated)
}
