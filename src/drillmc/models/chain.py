"""The torsional string as a model: N inertias joined by springs and dampers, a top boundary and
a bit-rock law (docs/spec.md sections 7 and 8); N = 1 under a prescribed speed with the paper's
law is the paper's model (sections 1-3).

A :class:`Chain` owns its physics: which parameters it has (names, units, signs, defaults: the
string's, the bit's and the rock transition's, its law's and its top's), what it stores
(:meth:`Chain.outputs`, :meth:`Chain.summaries`), its checks (the step's limits) and which
kernel integrates it: the paper's model runs the 1-DOF kernel (:mod:`drillmc.kernel.driver`,
its fast path and closed-form stick phases), every other chain the chain kernel
(:mod:`drillmc.kernel.chain`). Everything above the kernel asks the model, never a list of names.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ..laws import PAPER_LAW, Law
from ..schema import PARAMETERS, SUMMARIES, TRAJECTORIES, Field
from ..spec import ParameterSpec, non_negative, positive
from ..tops import PRESCRIBED, Top

#: The paper's parameters (docs/spec.md section 4), by name, as the schema lists them.
_PAPER = {f.name: f for f in PARAMETERS}


def _paper(name: str, low: float = -math.inf, strict: bool = False) -> ParameterSpec:
    f = _PAPER[name]
    return ParameterSpec(f.name, f.units, f.long_name, None, low, strict)


#: The bit's and the rock transition's parameters that every chain has, beyond its law's.
BIT = (_paper("c_b", 0.0),)
#: The Karnopp band of a law that sticks (not used numerically: the zero-speed instant is located).
BAND = (_paper("D_v", 0.0),)
#: The rock transition's times.
TIMES = (_paper("t1"), _paper("t2"))
#: The layer quantities' parameters, by quantity: the upper layer's and the lower layer's.
LAYERS = {
    "T_cb": (_paper("T_cb1", 0.0), _paper("T_cb2", 0.0)),
    "T_sb": (_paper("T_sb1", 0.0), _paper("T_sb2", 0.0)),
    "WOB": (
        non_negative("WOB1", "N", "weight on bit, upper layer", 150.0),
        non_negative("WOB2", "N", "weight on bit, lower layer", 250.0),
    ),
}

#: Most rows of state whose RK4 limit :meth:`Chain.stable_step` finds from the eigenvalues
#: themselves (dense, O(n^3): 30 ms at 200 rows); a longer chain's is bounded
#: (:meth:`Chain.stable_step_bound`).
EXACT_STATES = 200

#: The chain's trajectories beyond the paper model's (bit speed, torque on bit).
MOTOR_TORQUE = Field(
    "motor_torque",
    "N m",
    "torque driving the top (a prescribed speed's: the string's torque at the top)",
)
STRING_TORQUE = Field("string_torque", "N m", "torque in the string just above the bit")
SPEED = Field("speed", "rad/s", "speed of every inertia, the top first", dims=("inertia",))
#: The chain's summaries beyond the paper model's.
MOTOR_TORQUE_SWING = Field(
    "motor_torque_swing", "N m", "max - min of the motor torque over [t_end - 10 s, t_end]"
)


@dataclass(frozen=True)
class Chain:
    """A torsional string.

    Attributes
    ----------
    n
        Inertias below the top, the bit last (``N``).
    law
        The bit-rock law (:data:`drillmc.laws.LAWS`).
    top
        The top boundary (:data:`drillmc.tops.TOPS`).
    """

    n: int = 1
    law: Law = PAPER_LAW
    top: Top = PRESCRIBED

    @property
    def paper(self) -> bool:
        """The paper's model: one inertia under a prescribed speed, the paper's law."""
        return self.n == 1 and self.top.kind == PRESCRIBED.kind and self.law.name == PAPER_LAW.name

    @cached_property
    def string_names(self) -> dict[str, tuple[str, ...]]:
        """The string's parameters by kind, top to bottom: ``J``, ``k``, ``c`` per inertia and
        spring (the paper's ``J_b``, ``k``, ``c`` when ``N = 1``) and ``d``, the local damping of
        the inertias above the bit (the bit's is ``c_b``)."""
        if self.n == 1:
            return {"J": ("J_b",), "k": ("k",), "c": ("c",), "d": ()}
        return {
            "J": tuple(f"J_{i}" for i in range(1, self.n + 1)),
            "k": tuple(f"k_{i}" for i in range(1, self.n + 1)),
            "c": tuple(f"c_{i}" for i in range(1, self.n + 1)),
            "d": tuple(f"d_{i}" for i in range(1, self.n)),
        }

    @cached_property
    def parameters(self) -> tuple[ParameterSpec, ...]:
        """Every parameter, in the parameter matrix's column order (the paper's model: the
        schema's 13, in its order)."""
        if self.paper:
            return tuple(_paper(f.name) for f in PARAMETERS)
        names = self.string_names
        string = (
            *(
                positive(nm, "kg m2", f"inertia {i + 1} from the top", None)
                for i, nm in enumerate(names["J"])
            ),
            *(
                positive(nm, "N m/rad", f"torsional stiffness above inertia {i + 1}", None)
                for i, nm in enumerate(names["k"])
            ),
            *(
                non_negative(nm, "N m s/rad", f"torsional damping above inertia {i + 1}", None)
                for i, nm in enumerate(names["c"])
            ),
            *(
                non_negative(nm, "N m s/rad", f"local damping of inertia {i + 1}", 0.0)
                for i, nm in enumerate(names["d"])
            ),
        )
        if self.n == 1:
            string = tuple(_paper(nm) for nm in ("J_b", "c", "k"))
        layers = tuple(spec for q in self.law.layer for spec in LAYERS[q])
        return (
            *string,
            *BIT,
            *(BAND if self.law.sticks else ()),
            *self.law.parameters,
            *layers,
            *TIMES,
            *self.top.parameters,
        )

    @cached_property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @cached_property
    def index(self) -> dict[str, int]:
        """The parameter matrix's column of each parameter."""
        return {name: j for j, name in enumerate(self.names)}

    @property
    def n_inertias(self) -> int:
        """Inertias that move: the string's, and the top's when it is one."""
        return self.n + (1 if self.top.inertia else 0)

    @property
    def n_state(self) -> int:
        """Rows of the chain kernel's state vector."""
        return 2 * self.n + len(self.top.states)

    def outputs(self, all_speeds: bool = False) -> tuple[Field, ...]:
        """What a run stores per sample and output time (``speed`` also per inertia)."""
        if self.paper:
            return TRAJECTORIES
        return (*TRAJECTORIES, MOTOR_TORQUE, STRING_TORQUE, *((SPEED,) if all_speeds else ()))

    @property
    def summaries(self) -> tuple[Field, ...]:
        """The per-sample summaries (docs/spec.md section 6; a chain's also the motor torque's
        swing)."""
        if self.paper:
            return SUMMARIES
        return (*SUMMARIES, MOTOR_TORQUE_SWING)

    def growth_rate(self, values: Mapping[str, float], A: float, B: float) -> float:
        """The near-zero-speed growth rate of the bit's speed [1/s] at the parameter values
        ``values`` and layer values ``A``, ``B``: the law's negative damping less the bit's
        damping (the spring's ``c_N``, the mud's ``c_b``), over ``J_N`` (docs/spec.md section
        5)."""
        names = self.string_names
        net = self.law.steepest_fall(values, A, B) - values[names["c"][-1]] - values["c_b"]
        return max(net, 0.0) / values[names["J"][-1]]

    # ----------------------------------------------------------------------------------------
    # The step's limits (docs/spec.md sections 5 and 7)

    def growth_rate_bound(self, bounds: Mapping[str, tuple[float, float]]) -> float:
        """The largest near-zero-speed growth rate of the bit's speed over the configured
        values ``bounds`` (each parameter's range) [1/s]: :meth:`growth_rate` at the worst
        corner (the law's parameters at either end, the smallest inertia and damping, the
        widest gap between the layer quantities)."""
        names = self.string_names
        values = {name: lo for name, (lo, _) in bounds.items()}
        values[names["c"][-1]] = bounds[names["c"][-1]][0]
        layer = [LAYERS[q] for q in self.law.layer]
        A = min(bounds[spec.name][0] for spec in layer[0])
        B = max(bounds[spec.name][1] for spec in layer[-1])
        if len(self.law.layer) == 1:
            A = B  # one quantity (the weight on bit): its largest
        worst = 0.0
        law_names = [p.name for p in self.law.parameters]
        varied = [name for name in law_names if bounds[name][0] != bounds[name][1]]
        for name in law_names:
            values[name] = bounds[name][0]
        for corner in range(2 ** len(varied)):  # a point (a calibration's candidate): one
            for i, name in enumerate(varied):
                values[name] = bounds[name][(corner >> i) & 1]
            worst = max(worst, self.growth_rate(values, A, B))
        return worst

    def linear_rates(self, values: Mapping[str, float]) -> np.ndarray:
        """The matrix of the chain's linear part, ``dy/dt = A y + ...`` over the kernel's state
        (twists, speeds, the top's rows), at the parameter values ``values``: springs,
        dampers, local damping, a driven top's damping and controller, and for a law without a
        static torque its slope at zero speed (a damping); the friction's negative damping is
        :meth:`growth_rate`'s."""
        n, names = self.n, self.string_names
        J = np.array([values[nm] for nm in names["J"]])
        k = np.array([values[nm] for nm in names["k"]])
        c = np.array([values[nm] for nm in names["c"]])
        d = np.array([values[nm] for nm in names["d"]] + [values["c_b"]])
        if self.law.zero_slope is not None:  # the law's slope at w = 0, a damping
            d[-1] += self._law_slope(values)
        size = self.n_state
        A = np.zeros((size, size))
        top = 2 * n if self.top.inertia else None
        for i in range(n):  # d(phi_i)/dt = w_(i-1) - w_i
            A[i, n + i] = -1.0
            if i > 0:
                A[i, n + i - 1] = 1.0
            elif top is not None:
                A[i, top] = 1.0
        for i in range(n):  # J_i dw_i/dt = S_i - S_(i+1) - d_i w_i
            row = n + i
            A[row, i] += k[i] / J[i]
            A[row, row] -= (c[i] + d[i]) / J[i]
            if i > 0:
                A[row, row - 1] += c[i] / J[i]
            elif top is not None:
                A[row, top] += c[i] / J[i]
            if i < n - 1:
                A[row, i + 1] -= k[i + 1] / J[i]
                A[row, row] -= c[i + 1] / J[i]
                A[row, row + 1] += c[i + 1] / J[i]
        if top is not None:  # J_0 dw_0/dt = T_m - c_r w_0 - S_1 (the top's Linear)
            linear = self.top.linear
            J_0 = linear.mass(values)
            A[top, 0] -= k[0] / J_0
            A[top, top] -= (values[linear.damping] + c[0]) / J_0
            A[top, n] += c[0] / J_0
            if linear.gain is not None:  # T_m = k_p (Omega - w_0) + ...
                A[top, top] -= values[linear.gain] / J_0
            if linear.integral is not None:  # T_m = ... + k_i I, dI/dt = Omega - w_0
                A[top, top + 1] += values[linear.integral] / J_0
                A[top + 1, top] = -1.0
            for row, tau in linear.lags:  # tau dx/dt = -x + ...: a filter's state
                A[top + row, top + row] -= 1.0 / values[tau]
        return A

    def stable_step(self, bounds: Mapping[str, tuple[float, float]]) -> float:
        """The largest step [s] at which classical RK4 is stable for the chain's linear part
        (:meth:`linear_rates`) at its stiffest configured corner: every inertia at its smallest,
        every stiffness, damping and gain at its largest.

        Up to :data:`EXACT_STATES` rows of state the eigenvalues of :meth:`linear_rates` are
        found (dense, O(n^3)); beyond, :meth:`stable_step_bound` bounds them from two symmetric
        tridiagonal eigenvalues (a 1000-inertia string: 88 s of dense eigenvalues against
        milliseconds). Each model and ranges is worked out once a process (a sweep's cells and
        a study's configurations ask it again and again; 1.5 ms of eigenvalues and bisection
        for the 4-DOF string)."""
        key = tuple(sorted(bounds.items()))
        try:
            hash(key)
        except TypeError:  # a range that is not hashable: worked out afresh
            return self._stable_step(bounds)
        return _kept_stable_step(self, key)

    def _stable_step(self, bounds: Mapping[str, tuple[float, float]]) -> float:
        """:meth:`stable_step`, worked out."""
        if self.n_state > EXACT_STATES:
            return self.stable_step_bound(self.stiffest(bounds))
        return float(self.stable_steps([bounds])[0])

    def stiffest(self, bounds: Mapping[str, tuple[float, float]]) -> dict[str, float]:
        """The stiffest corner of ``bounds``: every inertia and a filter's time constant at its
        smallest (an inertia compensation at its largest), every other parameter at its
        largest (its smallest if that is infinite: a torque limit)."""
        linear = self.top.linear
        compensation = linear.compensation if linear is not None else None
        taus = {tau for _, tau in linear.lags} if linear is not None else set()
        values = {}
        for spec in self.parameters:
            lo, hi = bounds[spec.name]
            smallest = (spec.units == "kg m2" and spec.name != compensation) or spec.name in taus
            values[spec.name] = lo if smallest else (hi if math.isfinite(hi) else lo)
        return values

    def stable_steps(self, bounds: Sequence[Mapping[str, tuple[float, float]]]) -> np.ndarray:
        """:meth:`stable_step` of each of ``bounds`` [s], their eigenvalues at once (a
        calibration asks it of every candidate of a generation)."""
        if self.n_state > EXACT_STATES:
            return np.array([self.stable_step_bound(self.stiffest(b)) for b in bounds])
        corners = [self.linear_rates(self.stiffest(ranges)) for ranges in bounds]
        return rk4_limits(np.linalg.eigvals(np.array(corners))).min(axis=1)

    def pencil(self, values: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The linear part (:meth:`linear_rates`) as ``M q'' + C q' + K q = 0`` over the
        inertias' angles (a driven top's first): ``M`` the inertias, and ``C``, ``K``
        symmetric tridiagonal, each as ``(diagonal, off-diagonal)`` stacked ``(2, N)`` (the
        last off-diagonal entry 0). A prescribed top is the clamp ``k_1`` (a spring to
        ground), a PI's integral gain is a spring to ground on the top and its proportional
        gain a damping; the eigenvalues are :meth:`linear_rates`' (less its zeros)."""
        n, names = self.n, self.string_names
        top = 1 if self.top.inertia else 0
        linear = self.top.linear
        m = np.array(([linear.mass(values)] if top else []) + [values[nm] for nm in names["J"]])
        size = len(m)
        K, C = np.zeros((2, size)), np.zeros((2, size))
        for s in range(n):  # spring s joins the node above (none: the clamp) and the one below
            lower = s + top
            for matrix, value in ((K, values[names["k"][s]]), (C, values[names["c"][s]])):
                matrix[0, lower] += value
                if lower > 0:
                    matrix[0, lower - 1] += value
                    matrix[1, lower - 1] -= value
        local = [values[nm] for nm in names["d"]] + [values["c_b"] + self._law_slope(values)]
        C[0, top:] += local
        if top:
            C[0, 0] += values[linear.damping]
            if linear.gain is not None:
                C[0, 0] += values[linear.gain]
            if linear.integral is not None:
                K[0, 0] += values[linear.integral]
        return m, C, K

    def _law_slope(self, values: Mapping[str, float]) -> float:
        """A law without a static torque: its slope at zero speed (:meth:`Law.slope_bound`), a
        damping on the bit, at each layer quantity's larger layer value; 0 for one that
        sticks."""
        if self.law.zero_slope is None:
            return 0.0
        A, B = (
            max(values[spec.name] for spec in LAYERS[q])
            for q in (self.law.layer[0], self.law.layer[-1])
        )
        return self.law.slope_bound(values, A, B)

    def stable_step_bound(self, values: Mapping[str, float]) -> float:
        """A lower bound of the RK4 stability limit [s] of the linear part at ``values``.

        For an eigenvalue ``lam`` with vector ``x`` of :meth:`pencil`, ``lam^2 + c lam + k = 0``
        with ``c = x*Cx / x*Mx`` in ``[0, c_max]`` and ``k = x*Kx / x*Mx`` in ``[0, k_max]``,
        ``c_max``, ``k_max`` the largest eigenvalues of ``M^-1/2 C M^-1/2`` and ``M^-1/2 K
        M^-1/2`` (symmetric tridiagonal: :func:`scipy.linalg.eigvalsh_tridiagonal`). So every
        eigenvalue lies in ``[-c_max, 0]`` or in the half disc ``|lam| <= sqrt(k_max)``, ``Re lam
        >= -c_max / 2``; the step is the smallest :func:`rk4_limits` over that region's outer
        boundary, sampled (a lightly damped string's fastest mode lies on it, so the bound is
        within a few per cent of the exact limit)."""
        from scipy.linalg import eigvalsh_tridiagonal  # noqa: PLC0415

        m, C, K = self.pencil(values)
        scale = 1.0 / np.sqrt(m)
        largest = []
        for diag, off in (C, K):
            d = diag * scale * scale
            e = off[:-1] * scale[:-1] * scale[1:]
            if len(d) == 1:
                largest.append(float(d[0]))
                continue
            top = len(d) - 1
            largest.append(
                float(eigvalsh_tridiagonal(d, e, select="i", select_range=(top, top))[0])
            )
        c_max, k_max = max(largest[0], 0.0), max(largest[1], 0.0)
        rho, gamma = math.sqrt(k_max), 0.5 * c_max
        points = [complex(-c_max, 0.0)]
        if rho > 0:
            widest = math.acos(-min(gamma / rho, 1.0))
            points += [
                rho * complex(math.cos(t), math.sin(t))
                for t in np.linspace(0.5 * math.pi, widest, 256)
            ]
            if gamma < rho:
                height = math.sqrt(rho * rho - gamma * gamma)
                points += [complex(-gamma, y) for y in np.linspace(0.0, height, 128)]
        return float(rk4_limits(np.array(points)).min()) * (1.0 - 1e-3)  # the sampling's margin

    def rate_terms(self, values: Mapping[str, float]) -> list[tuple[float, tuple[str, ...], str]]:
        """Each term of the linear part with the rate it alone gives [1/s], for a message that
        names what is stiff: ``(rate, parameters, what)``, a spring's ``sqrt(k (1/J_a +
        1/J_b))``, a damping's ``c (1/J_a + 1/J_b)`` (one inertia: ``c / J``), a PI's gains
        ``k_p / J_0`` and ``sqrt(k_i / J_0)``, the law's slope at zero speed over ``J_N``. Not
        finite: the term is beyond floating point."""
        n, names = self.n, self.string_names
        J = list(names["J"])
        linear = self.top.linear
        nodes = ([linear.inertia] if self.top.inertia else []) + J
        top = 1 if self.top.inertia else 0
        mass = {nm: values[nm] for nm in J}  # the top's: what it moves as (J_0 - J_c)
        if top:
            mass[linear.inertia] = linear.mass(values)
        terms = []
        with np.errstate(all="ignore"):
            for s in range(n):
                below = (nodes[s + top],)
                above = (nodes[s + top - 1],) if s + top > 0 else ()
                inverse = sum(1.0 / np.float64(mass[nm]) for nm in (*above, *below))
                k, c = names["k"][s], names["c"][s]
                terms.append((float(np.sqrt(values[k] * inverse)), (k, *above, *below), "spring"))
                terms.append((float(values[c] * inverse), (c, *above, *below), "damping"))
            for i, d in enumerate(names["d"]):
                terms.append((float(np.float64(values[d]) / values[J[i]]), (d, J[i]), "damping"))
            terms.append(
                (float(np.float64(values["c_b"]) / values[J[-1]]), ("c_b", J[-1]), "damping")
            )
            slope = self._law_slope(values)
            if slope:
                terms.append(
                    (
                        float(np.float64(slope) / values[J[-1]]),
                        (self.law.zero_slope_term[0], J[-1]),
                        "law",
                    )
                )
            if top:
                J_0 = linear.inertia
                terms.append(
                    (
                        float(np.float64(values[linear.damping]) / mass[J_0]),
                        (linear.damping, J_0),
                        "damping",
                    )
                )
                if linear.gain is not None:
                    terms.append(
                        (
                            float(np.float64(values[linear.gain]) / mass[J_0]),
                            (linear.gain, J_0),
                            "gain",
                        )
                    )
                if linear.integral is not None:
                    terms.append(
                        (
                            float(np.sqrt(np.float64(values[linear.integral]) / mass[J_0])),
                            (linear.integral, J_0),
                            "gain",
                        )
                    )
                for _, tau in linear.lags:
                    terms.append((float(1.0 / np.float64(values[tau])), (tau,), "filter"))
        return terms


#: The paper's model (docs/spec.md sections 1-4).
PAPER = Chain()


@lru_cache(maxsize=1024)
def _kept_stable_step(model: Chain, bounds: tuple[tuple[str, tuple[float, float]], ...]) -> float:
    """:meth:`Chain.stable_step` of ``model`` over ``bounds`` (its items, sorted), kept."""
    return model._stable_step(dict(bounds))


def rk4_limits(lam: np.ndarray) -> np.ndarray:
    """The largest ``h`` with ``|R(lam h)| <= 1`` for RK4's stability polynomial ``R(z) = 1 + z +
    z^2/2 + z^3/6 + z^4/24``, for each eigenvalue of ``lam`` (bisection from ``h = 0``; ``inf``
    for a growing mode, which RK4 follows rather than damps, for a zero eigenvalue, and where
    none is reached)."""
    lam = np.asarray(lam, dtype=complex)
    size = np.abs(lam)
    finite = (size > 0.0) & ~(lam.real > 1e-9 * size)  # a growing mode: no step makes it stable
    size = np.where(finite, size, 1.0)

    def grows(h: np.ndarray) -> np.ndarray:
        z = lam * h
        return np.abs(1 + z + z * z / 2 + z**3 / 6 + z**4 / 24) > 1.0 + 1e-12

    hi = 3.0 / size
    for _ in range(40):  # double until past the boundary (6e5 / |lam| at most)
        out = ~grows(hi) & finite & (hi <= 1e6 / size)
        if not out.any():
            break
        hi = np.where(out, 2.0 * hi, hi)
    finite &= grows(hi)
    lo = np.zeros_like(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        up = grows(mid)
        hi, lo = np.where(up, mid, hi), np.where(up, lo, mid)
    return np.where(finite, lo, math.inf)


def chain_inertias(
    model: Chain, values: Mapping[str, float]
) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """The inertias [kg m2] and springs [N m/rad] that :func:`drillmc.models.modes.
    natural_modes` takes, top first, and the inertias' names: a driven top is the first, free
    inertia (its controller is not a spring); a prescribed top is the clamp ``k_1`` holds."""
    names = model.string_names
    J = [values[nm] for nm in names["J"]]
    k = [values[nm] for nm in names["k"]]
    labels = [*(f"J_{i}" for i in range(1, model.n)), "bit"] if model.n > 1 else ["bit"]
    if model.top.inertia:
        return (np.array([model.top.linear.mass(values), *J]), np.array(k), ("top", *labels))
    return np.array(J), np.array(k), tuple(labels)
