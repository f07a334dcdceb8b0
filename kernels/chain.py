"""Event-driven reference for strings of N inertias (docs/spec.md sections 7 and 8).

Independent of the drillmc package (it imports nothing of it): the yardstick the package's
fixed-step kernel for chains is checked against. One run at a time, ``scipy.integrate.solve_ivp``
(DOP853, tight tolerances) between events; every switch of the model is a terminal event or a
segment boundary, so each integration sees smooth equations only:

- the rock profile's kinks and jump, and every knot of a record (a prescribed top speed, a PI set
  speed, a WOB record) are segment boundaries; on a segment every profile and record is linear
  in time, evaluated right-continuously at its start (a step takes its later value at the jump);
- stick at the bit only: while stuck ``w_N = 0`` exactly and the bit's row leaves the system
  (its derivative is zero), every other inertia, the top and the PI integral move on; break-away
  is the first root of ``|T_eb(t)| - T_sb(t)`` (two terminal events, ``+-T_eb - T_sb``);
- a slip phase has ``s = sign(w_N)`` frozen and the law's smooth continuation in ``s*w_N``; it ends
  where ``s*w_N`` falls to 0 (terminal event); there the bit sticks if ``|T_eb| <= T_sb``, else it
  slips on in the direction of ``T_eb``;
- a PI controller (``pi``, ``soft_speed``, ``z_torque``) with a torque limit ``L`` has three
  modes on its command before the limit, ``q``: free (``T_m = q``, ``dI/dt = e``), clipped
  (``T_m = +-L``, ``dI/dt = 0``: anti-windup) and, where neither is consistent at the limit (the
  clipped motion would leave the limit inwards while the free one would cross it outwards), held
  at the limit with the integral moving just enough to keep ``q = +-L`` (the Filippov solution;
  the limit of any smoothed clip). ``q = k_p e + k_i I`` (``e`` the ``z_torque``'s corrected
  error), the ``soft_speed``'s ``k_p e + k_i I + J_c dw_0/dt`` of its free motion, ``(J u - J_c
  (c_r w_0 + S_1)) / (J - J_c)``; the rate of ``q`` along the clipped motion is taken from the
  right-hand side itself (the ``soft_speed``'s holds ``dS_1/dt``, the string's). The switches are
  terminal events on ``+-q - L`` and on the held mode's two rates.

Model (docs/spec.md section 7): twists ``phi_i = theta_(i-1) - theta_i``, speeds ``w_i``,
``S_i = c_i (w_(i-1) - w_i) + k_i phi_i``, ``J_i dw_i/dt = S_i - S_(i+1) - d_i w_i`` for the pipes,
``J_N dw_N/dt = T_eb - T_fb`` with ``T_eb = S_N - (c_b + d_N) w_N`` at the bit (a local damping
``d_N`` given on the bit adds to the mud's ``c_b``), and for a driven top
``J_0 dw_0/dt = T_m - c_r w_0 - S_1``. N = 1 under a constant prescribed speed is the paper's
model (docs/spec.md section 1) and agrees with ``kernels/reference.py``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

LAWS = ("karnopp_exp", "coulomb", "stribeck", "field")
TOPS = ("speed", "torque", "pi", "soft_speed", "z_torque")
#: Cap on exponents: a trial step far past w = 0 at loose tolerance must not overflow (the error
#: control rejects it), as in kernels/reference.py.
EXP_CAP = 700.0


class _Record:
    """A piecewise-linear function of time given by knots, held constant outside them."""

    def __init__(self, times, values, what: str) -> None:
        self.t = np.asarray(times, dtype=float).ravel()
        self.v = np.asarray(values, dtype=float).ravel()
        if self.t.size == 0 or self.t.size != self.v.size:
            raise ValueError(f"{what}: times and values must be non-empty and of equal length")
        if not (np.all(np.isfinite(self.t)) and np.all(np.isfinite(self.v))):
            raise ValueError(f"{what}: times and values must be finite")
        if np.any(np.diff(self.t) <= 0):
            raise ValueError(f"{what}: times must increase strictly")

    def __call__(self, x: float) -> float:
        return float(np.interp(x, self.t, self.v))

    def knots(self) -> list[float]:
        return [float(x) for x in self.t]


class _Constant:
    def __init__(self, value: float) -> None:
        self.value = float(value)

    def __call__(self, x: float) -> float:
        return self.value

    def knots(self) -> list[float]:
        return []


def _schedule(value, what: str):
    """A constant, or a ``(times, values)`` record."""
    if isinstance(value, (tuple, list)) and len(value) == 2 and np.ndim(value[0]) == 1:
        return _Record(value[0], value[1], what)
    return _Constant(float(value))


class _Rock:
    """The rock's torques (``T_cb``, ``T_sb``) or the field law's ``WOB`` as functions of time.

    A transition between two layers (docs/spec.md section 3: ``shape`` "step" or "linear",
    ``step_at`` "midpoint", "t1" or "t2", right-continuous at the jump) or, for ``WOB`` only,
    a record ``wob=(times, values)``.
    """

    def __init__(self, rock: dict, names: tuple[str, ...]) -> None:
        self.names = names
        self.record = None
        if "wob" in rock:
            if names != ("WOB",):
                raise ValueError("rock: a 'wob' record is for the field law only")
            self.record = _Record(*rock["wob"], what="rock.wob")
            self.breaks = self.record.knots()
            return
        missing = [f"{n}{i}" for n in names for i in (1, 2) if f"{n}{i}" not in rock]
        missing += [key for key in ("t1", "t2") if key not in rock]
        if missing:
            raise ValueError(f"rock: missing {', '.join(missing)}")
        self.v1 = np.array([float(rock[f"{n}1"]) for n in names])
        self.v2 = np.array([float(rock[f"{n}2"]) for n in names])
        self.t1, self.t2 = float(rock["t1"]), float(rock["t2"])
        if not self.t1 <= self.t2:
            raise ValueError("rock: t1 must not exceed t2")
        self.shape = rock.get("shape", "step")
        step_at = rock.get("step_at", "midpoint")
        if self.shape not in ("step", "linear"):
            raise ValueError(f"rock: shape {self.shape!r} is not 'step' or 'linear'")
        if step_at not in ("midpoint", "t1", "t2"):
            raise ValueError(f"rock: step_at {step_at!r} is not 'midpoint', 't1' or 't2'")
        if self.shape == "linear" and self.t1 == self.t2:
            self.shape, step_at = "step", "t1"  # a ramp of no length is a step
        self.t_jump = {"midpoint": 0.5 * (self.t1 + self.t2), "t1": self.t1, "t2": self.t2}[
            step_at
        ]
        self.breaks = [self.t1, self.t2] if self.shape == "linear" else [self.t_jump]

    def _value(self, x: float, right: bool) -> np.ndarray:
        if self.record is not None:
            return np.array([self.record(x)])
        if self.shape == "step":
            f = 1.0 if (x > self.t_jump or (x == self.t_jump and right)) else 0.0
        else:
            f = min(max((x - self.t1) / (self.t2 - self.t1), 0.0), 1.0)
        return self.v1 + f * (self.v2 - self.v1)

    def segment(self, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
        """Values at ``a`` (right limit) and slopes on the segment ``[a, b]`` (linear on it)."""
        va = self._value(a, right=True)
        if self.record is None and self.shape == "step":
            return va, np.zeros_like(va)
        return va, (self._value(b, right=False) - va) / (b - a)


def _law(law: dict):
    """The slip torque ``T_fb(s, w, values)`` with ``s`` frozen, and whether the law sticks."""
    name = law.get("name")
    if name not in LAWS:
        raise ValueError(f"law: name {name!r} is not one of {', '.join(LAWS)}")
    if name == "karnopp_exp":
        g = float(law["gamma_b"])

        def slip(s: float, w: float, v) -> float:
            Tc, Ts = v
            return s * (Tc + (Ts - Tc) * math.exp(min(-g * s * w, EXP_CAP)))

    elif name == "coulomb":

        def slip(s: float, w: float, v) -> float:
            return s * v[0]

    elif name == "stribeck":
        w_s, delta = float(law["w_s"]), float(law["delta"])
        if not (w_s > 0 and delta > 0):
            raise ValueError("law: stribeck needs w_s > 0 and delta > 0")

        def slip(s: float, w: float, v) -> float:
            Tc, Ts = v
            x = s * w / w_s
            # odd continuation past w = 0 (delta = 1: karnopp_exp's continuation)
            xe = math.copysign(abs(x) ** delta, x)
            return s * (Tc + (Ts - Tc) * math.exp(min(-xe, EXP_CAP)))

    else:
        a0, a1, a2, a3 = (float(x) for x in law["a"])

        def slip(s: float, w: float, v) -> float:
            return v[0] * a0 * (math.tanh(a1 * w) + a2 * w / (1.0 + a3 * w * w))

    return slip, name != "field"


def _sign(x: float) -> float:
    return -1.0 if x < 0 else 1.0


def simulate_chain(
    J,
    k,
    c,
    *,
    d=None,
    c_b: float,
    law: dict,
    rock: dict,
    top: dict,
    t_end: float,
    output_dt: float,
    initial: dict | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    method: str = "DOP853",
) -> dict:
    """Solve one run of a string of N inertias; outputs on ``arange(n) * output_dt``.

    ``J``, ``k``, ``c``, ``d`` (N,), top to bottom, the bit last; ``k[0]``, ``c[0]`` join ``J[0]``
    to the top. ``top``: ``dict(kind="speed", Omega=, drive=None|(times, speeds))``,
    ``dict(kind="torque", J=, c_r=, torque=)``, ``dict(kind="pi", J=, c_r=, speed=value|(times,
    speeds), k_p=, k_i=, limit=None|value)``, ``dict(kind="soft_speed", ..., J_c=)`` (a PI with
    inertia compensation: ``T_m = k_p e + k_i int e + J_c dw_0/dt``, the whole command clipped
    by ``limit``) or ``dict(kind="z_torque", ..., g=, zeta=, hp=, lp=)`` (``e = Omega - LP(w_0)
    - g LP(HP(tau))/zeta``, ``tau = LP(T_m) - J dw_0/dt``, first-order filters of time
    constants ``lp`` and ``hp`` [s]; ``limit`` clips ``T_m``, the filter's input). ``law``:
    ``dict(name="karnopp_exp", gamma_b=)``, ``dict(name="coulomb")``, ``dict(name="stribeck",
    w_s=, delta=)``, ``dict(name="field", a=(a0, a1, a2, a3))``. ``rock``: ``T_cb1, T_cb2,
    T_sb1, T_sb2`` (``WOB1, WOB2`` for the field law, or ``wob=(times, values)``), ``t1, t2,
    shape, step_at``. ``initial``: ``speeds`` (N,; or N + 1 with the top's first for a driven
    top), ``twists`` (N,), ``integral``; by default at rest, untwisted, the bit stuck.

    Returns ``time``, ``bit_speed``, ``torque_on_bit`` (in stick ``T_eb``, in slip the law's
    torque), ``speeds`` (N + 1, n: the top's speed first), ``twists`` (N, n), ``motor_torque``
    (a prescribed top: the torque it applies, ``S_1``), ``integral`` (zeros unless PI), and the
    event instants ``stick_starts`` (the stick the run may start in is not one) and
    ``breakaways``; ``events``, every event in order: ``time``, ``kind`` ("stick",
    "breakaway", "reversal": a slip phase that ends with the bit turning back at once; for a
    limited PI the mode it enters, "clip", "free" or "hold"), and the state just after it
    (``speeds``, ``twists``, ``integral``, ``T_eb``, ``motor_torque``). Outputs are
    right-continuous at events. A limit needs ``k_i > 0``.
    """
    J = np.asarray(J, dtype=float).ravel()
    N = J.size
    if N < 1:
        raise ValueError("J: at least one inertia")
    k = np.asarray(k, dtype=float).ravel()
    c = np.asarray(c, dtype=float).ravel()
    d = np.zeros(N) if d is None else np.asarray(d, dtype=float).ravel()
    for name, a in (("k", k), ("c", c), ("d", d)):
        if a.size != N:
            raise ValueError(f"{name}: {a.size} values for {N} inertias")
    if not (np.all(J > 0) and np.all(k > 0) and np.all(c >= 0) and np.all(d >= 0)):
        raise ValueError("J and k must be positive, c and d non-negative")
    c_b = float(c_b)
    cb_bit = c_b + d[-1]
    if not (t_end > 0 and output_dt > 0):
        raise ValueError("t_end and output_dt must be positive")

    slip, sticky = _law(law)
    prof = _Rock(rock, ("T_cb", "T_sb") if sticky else ("WOB",))

    kind = top.get("kind")
    if kind not in TOPS:
        raise ValueError(f"top: kind {kind!r} is not one of {', '.join(TOPS)}")
    driven = kind != "speed"
    is_pi = kind in ("pi", "soft_speed", "z_torque")  # a PI on a speed error: an integral
    L = math.inf
    J_c = 0.0
    if kind == "soft_speed":
        J_c = float(top.get("J_c", 0.0))
    if kind == "z_torque":
        g, zeta = float(top["g"]), float(top["zeta"])
        hp, lp = float(top["hp"]), float(top["lp"])
        if not (zeta > 0 and hp > 0 and lp > 0):
            raise ValueError("top: zeta, hp and lp must be positive")
    if kind == "speed":
        speed = _schedule(
            top["drive"] if top.get("drive") is not None else top["Omega"], "top.drive"
        )
    elif is_pi:
        speed = _schedule(top["speed"], "top.speed")
        k_p, k_i = float(top["k_p"]), float(top["k_i"])
        limit = top.get("limit")
        L = math.inf if limit is None else float(limit)
        if not L > 0:
            raise ValueError("top: limit must be positive")
        if k_i <= 0 and L < math.inf:
            raise ValueError("top: a torque limit needs k_i > 0")
    else:
        speed = _Constant(0.0)
        T_motor = float(top["torque"])
    if driven:
        J0, c_r = float(top["J"]), float(top["c_r"])
        if not (J0 > 0 and c_r >= 0 and 0 <= J_c < J0):
            raise ValueError("top: J must be positive, c_r non-negative, 0 <= J_c < J")

    # State: [w_0 (driven top)] [I (PI)] [the z_torque's filters: LP(w_0), LP(T_m), HP's
    # low-pass of tau, LP(HP(tau))] phi_1..phi_N w_1..w_N.
    filters = 4 if kind == "z_torque" else 0
    i_phi = int(driven) + int(is_pi) + filters
    i_w = i_phi + N
    i_bit = i_w + N - 1
    n_state = i_w + N
    init = initial or {}
    speeds0 = np.zeros(N + int(driven)) if init.get("speeds") is None else init["speeds"]
    speeds0 = np.asarray(speeds0, dtype=float).ravel()
    if driven and speeds0.size == N:
        speeds0 = np.concatenate([[0.0], speeds0])
    if speeds0.size != N + int(driven):
        raise ValueError(f"initial.speeds: {speeds0.size} values, expected {N + int(driven)}")
    twists0 = np.zeros(N) if init.get("twists") is None else init["twists"]
    twists0 = np.asarray(twists0, dtype=float).ravel()
    if twists0.size != N:
        raise ValueError(f"initial.twists: {twists0.size} values for {N} springs")
    y = np.zeros(n_state)
    if driven:
        y[0] = speeds0[0]
    if is_pi:
        y[1] = float(init.get("integral", 0.0))
    y[i_phi:i_w] = twists0
    y[i_w:] = speeds0[int(driven) :]

    knots = prof.breaks + speed.knots()
    breaks = sorted({float(b) for b in knots if 0.0 < b < t_end})
    n = round(t_end / output_dt) + 1
    grid = np.arange(n) * output_dt
    out = {
        "bit_speed": np.full(n, np.nan), "torque_on_bit": np.full(n, np.nan),
        "speeds": np.full((N + 1, n), np.nan), "twists": np.full((N, n), np.nan),
        "motor_torque": np.full(n, np.nan), "integral": np.zeros(n),
    }  # fmt: skip
    sticks: list[float] = []
    breakaways: list[float] = []

    # -- the equations, given the modes and the segment -------------------------------------
    class Seg:
        """The current segment's linear profile and top speed, and the modes."""

        a = 0.0
        va = np.zeros(2)
        sa = np.zeros(2)
        Oa = 0.0
        Os = 0.0
        stuck = False
        s = 1.0
        pi = "free"  # "free", "clip" or "hold"
        sigma = 1.0

    seg = Seg()

    def set_segment(a: float, b: float) -> None:
        seg.a = a
        seg.va, seg.sa = prof.segment(a, b)
        seg.Oa = speed(a)
        seg.Os = (speed(b) - seg.Oa) / (b - a)

    def rock_at(x: float) -> np.ndarray:
        return seg.va + seg.sa * (x - seg.a)

    def set_speed(x: float) -> float:
        return seg.Oa + seg.Os * (x - seg.a)

    def top_speed(x: float, y: np.ndarray) -> float:
        return y[0] if driven else set_speed(x)

    def springs(x: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Relative speeds ``w_(i-1) - w_i`` and spring-damper torques ``S_i``."""
        w = y[i_w:]
        up = np.empty(N)
        up[0] = top_speed(x, y)
        up[1:] = w[:-1]
        rel = up - w
        return rel, c * rel + k * y[i_phi:i_w]

    def error(x: float, y: np.ndarray) -> float:
        """The speed error the PI acts on [rad/s] (the z_torque's corrected by the torque)."""
        if kind == "z_torque":
            return set_speed(x) - y[2] - g * y[5] / zeta
        return set_speed(x) - y[0]

    def top_acceleration(x: float, y: np.ndarray, S1: float) -> float:
        if kind == "soft_speed" and seg.pi == "free":  # T_m = u + J_c dw_0/dt: J - J_c
            u = k_p * error(x, y) + k_i * y[1]
            return (u - c_r * y[0] - S1) / (J0 - J_c)
        return (motor(x, y, S1) - c_r * y[0] - S1) / J0

    def motor(x: float, y: np.ndarray, S1: float) -> float:
        if kind == "speed":
            return S1
        if kind == "torque":
            return T_motor
        if seg.pi != "free":
            return seg.sigma * L
        if kind == "soft_speed":
            return k_p * error(x, y) + k_i * y[1] + J_c * top_acceleration(x, y, S1)
        return k_p * error(x, y) + k_i * y[1]

    def command(x: float, y: np.ndarray) -> float:
        """The PI's command before the limit, ``q`` [N m] (module docstring)."""
        u = k_p * error(x, y) + k_i * y[1]
        if kind == "soft_speed":
            S1 = springs(x, y)[1][0]
            return (J0 * u - J_c * (c_r * y[0] + S1)) / (J0 - J_c)
        return u

    # dq/dI: how the command moves with the integral [N m/rad]
    beta = k_i * J0 / (J0 - J_c) if kind == "soft_speed" else k_i if is_pi else 0.0

    def command_rate(dy: np.ndarray) -> float:
        """The rate of the command ``q`` along the rates ``dy`` [N m/s] (the set speed's from
        the segment)."""
        if kind == "z_torque":
            de = seg.Os - dy[2] - g * dy[5] / zeta
        else:
            de = seg.Os - dy[0]
        du = k_p * de + k_i * dy[1]
        if kind == "soft_speed":  # S_1 = c_1 (w_0 - w_1) + k_1 phi_1
            dS1 = c[0] * (dy[0] - dy[i_w]) + k[0] * dy[i_phi]
            return (J0 * du - J_c * (c_r * dy[0] + dS1)) / (J0 - J_c)
        return du

    def rhs(x: float, y: np.ndarray) -> np.ndarray:
        rel, S = springs(x, y)
        w = y[i_w:]
        dy = np.empty(n_state)
        dy[i_phi:i_w] = rel
        dw = dy[i_w:]
        dw[:-1] = (S[:-1] - S[1:] - d[:-1] * w[:-1]) / J[:-1]
        if seg.stuck:
            dw[-1] = 0.0
        else:
            wb = w[-1]
            dw[-1] = (S[-1] - cb_bit * wb - slip(seg.s, wb, rock_at(x))) / J[-1]
        if driven:
            dy[0] = top_acceleration(x, y, S[0])
            if kind == "z_torque":  # the filters, each lp or hp dz/dt = input - z
                tau = y[3] - J0 * dy[0]  # the string's torque estimated at the top
                dy[2] = (y[0] - y[2]) / lp
                dy[3] = (motor(x, y, S[0]) - y[3]) / lp
                dy[4] = (tau - y[4]) / hp
                dy[5] = (tau - y[4] - y[5]) / lp
            if is_pi:
                dy[1] = error(x, y) if seg.pi == "free" else 0.0
                if seg.pi == "hold":  # held at the limit: the command q stays sigma*L
                    dy[1] = -command_rate(dy) / beta
        return dy

    def T_eb(x: float, y: np.ndarray) -> float:
        return springs(x, y)[1][-1] - cb_bit * (0.0 if seg.stuck else y[i_bit])

    def pi_rates(x: float, y: np.ndarray, sigma: float) -> tuple[float, float]:
        """At the limit ``sigma*q = L``: the rate of ``sigma*q`` clipped and free (the motions
        differ in the integral's rate alone, ``dq/dt`` by ``beta e``)."""
        mode = seg.pi, seg.sigma
        seg.pi, seg.sigma = "clip", sigma
        a = sigma * command_rate(rhs(x, y))
        seg.pi, seg.sigma = mode
        return a, a + sigma * beta * error(x, y)

    def pi_decide(x: float, y: np.ndarray, sigma: float) -> None:
        """The PI's mode at the limit ``sigma*q = L``."""
        a, b = pi_rates(x, y, sigma)
        if a < 0 and b < 0:
            seg.pi = "free"
        elif a > 0 and b > 0:
            seg.pi, seg.sigma = "clip", sigma
        elif a <= 0 <= b:
            seg.pi, seg.sigma = "hold", sigma
        # else both motions leave the limit: keep the mode it arrived in

    def events() -> tuple[list, list[str]]:
        fns, tags = [], []

        def add(fn, direction: float, tag: str) -> None:
            fn.terminal = True
            fn.direction = direction
            fns.append(fn)
            tags.append(tag)

        if sticky and seg.stuck:
            add(lambda x, y: T_eb(x, y) - rock_at(x)[1], 1.0, "break")
            add(lambda x, y: -T_eb(x, y) - rock_at(x)[1], 1.0, "break")
        elif sticky:
            add(lambda x, y: seg.s * y[i_bit], -1.0, "slip_end")
        if is_pi and L < math.inf:
            if seg.pi == "free":
                add(lambda x, y: command(x, y) - L, 1.0, "clip+")
                add(lambda x, y: -command(x, y) - L, 1.0, "clip-")
            elif seg.pi == "clip":
                add(lambda x, y: seg.sigma * command(x, y) - L, -1.0, "unclip")
            else:
                add(lambda x, y: pi_rates(x, y, seg.sigma)[0], 1.0, "hold_to_clip")
                add(lambda x, y: pi_rates(x, y, seg.sigma)[1], -1.0, "hold_to_free")
        return fns, tags

    def observe(i: int, x: float, y: np.ndarray) -> None:
        rel, S = springs(x, y)
        w_bit = 0.0 if (sticky and seg.stuck) else y[i_bit]
        v = rock_at(x)
        if sticky and seg.stuck:
            Teb, Ts = S[-1], v[1]
            T_fb = Teb if abs(Teb) <= Ts else math.copysign(Ts, Teb)
        else:
            T_fb = slip(seg.s, w_bit, v)
        out["bit_speed"][i] = w_bit
        out["torque_on_bit"][i] = T_fb
        out["speeds"][0, i] = top_speed(x, y)
        out["speeds"][1:, i] = y[i_w:]
        out["speeds"][N, i] = w_bit
        out["twists"][:, i] = y[i_phi:i_w]
        out["motor_torque"][i] = motor(x, y, S[0])
        if is_pi:
            out["integral"][i] = y[1]

    def log(x: float, what: str, y: np.ndarray) -> None:
        """An event: its instant, what began there and the state just after it."""
        top_w = top_speed(x, y)
        S = springs(x, y)[1]
        event_log.append({
            "time": x, "kind": what,
            "speeds": np.concatenate([[top_w], y[i_w:]]), "twists": y[i_phi:i_w].copy(),
            "integral": y[1] if is_pi else 0.0, "T_eb": S[-1] - cb_bit * y[i_bit],
            "motor_torque": motor(x, y, S[0]),
        })  # fmt: skip

    event_log: list[dict] = []

    # -- the initial modes ----------------------------------------------------------------------
    set_segment(0.0, breaks[0] if breaks else t_end)
    seg.stuck = sticky and y[i_bit] == 0.0
    seg.s = _sign(y[i_bit])
    if is_pi and L < math.inf:
        u0 = command(0.0, y)
        if abs(u0) > L:
            seg.pi, seg.sigma = "clip", _sign(u0)
        elif abs(u0) == L:
            pi_decide(0.0, y, _sign(u0))

    # -- events and segments ------------------------------------------------------------------
    t = 0.0
    idle = 0
    while t < t_end:
        te = next((b for b in breaks if b > t), t_end)
        set_segment(t, te)
        if is_pi and seg.pi == "hold":
            pi_decide(t, y, seg.sigma)  # a set-speed knot changes the held mode's rates
        if sticky and seg.stuck:
            Teb = T_eb(t, y)
            if abs(Teb) > rock_at(t)[1]:  # e.g. T_sb falls below |T_eb| at a step
                seg.stuck, seg.s = False, _sign(Teb)
                breakaways.append(t)
                log(t, "breakaway", y)
        fns, tags = events()
        sol = solve_ivp(
            rhs, (t, te), y, method=method, rtol=rtol, atol=atol,
            events=fns or None, dense_output=True,
        )  # fmt: skip
        if sol.status < 0:
            raise RuntimeError(f"chain reference: solve_ivp failed at t = {t}: {sol.message}")
        tag = None
        if sol.status == 1:
            j = next(j for j, te_j in enumerate(sol.t_events) if te_j.size)
            tag = tags[j]
            t_new, y_new = float(sol.t_events[j][0]), np.array(sol.y_events[j][0])
        else:
            t_new, y_new = te, np.array(sol.y[:, -1])
        idx = np.flatnonzero((grid >= t) & (grid < t_new))
        if idx.size:
            Y = sol.sol(grid[idx])
            for j, i in enumerate(idx):
                observe(i, grid[i], Y[:, j])
        idle = idle + 1 if t_new == t else 0
        if idle > 100:
            raise RuntimeError(f"chain reference: no progress at t = {t}")
        t, y = t_new, y_new
        if tag is None:
            continue
        what = tag
        if tag == "slip_end":
            y[i_bit] = 0.0
            Teb = T_eb(t, y)
            if abs(Teb) <= rock_at(t)[1]:
                seg.stuck = True
                sticks.append(t)
                what = "stick"
            else:
                seg.s = _sign(Teb)
                what = "reversal"
        elif tag == "break":
            Teb = T_eb(t, y)
            seg.stuck, seg.s = False, _sign(Teb)
            breakaways.append(t)
            what = "breakaway"
        elif tag in ("clip+", "clip-", "unclip"):
            sigma = seg.sigma if tag == "unclip" else (1.0 if tag == "clip+" else -1.0)
            before = seg.pi
            pi_decide(t, y, sigma)
            if seg.pi == before:  # arrived and both motions leave: cross
                seg.pi, seg.sigma = ("clip", sigma) if before == "free" else ("free", sigma)
            what = seg.pi
        elif tag == "hold_to_clip":
            seg.pi = what = "clip"
        elif tag == "hold_to_free":
            seg.pi = what = "free"
        log(t, what, y)

    # The last output time, t_end itself, right-continuous.
    set_segment(t_end, t_end + 1.0)
    observe(n - 1, t_end, y)
    return {
        "time": grid,
        **out,
        "stick_starts": sticks,
        "breakaways": breakaways,
        "events": event_log,
    }
