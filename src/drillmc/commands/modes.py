"""``drillmc modes``: a string's natural modes, and their figure."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from ..errors import ConfigError


def handle(args: argparse.Namespace) -> int:
    from ..config import load_config  # noqa: PLC0415
    from ..models.chain import chain_inertias  # noqa: PLC0415
    from ..models.damping import format_damped, reflection  # noqa: PLC0415
    from ..models.modes import format_table, natural_modes  # noqa: PLC0415

    if args.modes is not None and args.modes < 1:
        raise ConfigError("--modes", f"{args.modes} is not a number of modes >= 1")
    figure, fmt = _figure_name(args.plot) if args.plot is not None else (None, None)
    if figure is not None:
        from ..files import check_not_input  # noqa: PLC0415

        check_not_input([figure], [args.config])
    # the model alone: the step and the output grid are not the modes' (numerics=False)
    config = load_config(args.config, overrides=args.overrides, numerics=False)
    # a parameter table's centre is its values' mean (--deterministic has none to give)
    values = {
        name: float(p.centre() if p.sample_values is None else p.sample_values.mean())
        for name, p in config.parameters.items()
    }
    J, k, names = chain_inertias(config.model, values)
    found = natural_modes(J, k, top_free=config.model.top.inertia)
    top = "free (a driven top)" if config.model.top.inertia else "clamped (a prescribed speed)"
    print(f"{config.model.n} inertias below the top, the top {top}; at the parameters' means")
    print(format_table(found, names, n_modes=args.modes), end="")
    damped, zeta, source = _damped(config, values, args.layer)
    r = reflection(config.model, values, 2 * np.pi * damped.frequencies, zeta)
    print(f"\ndamped modes, the top and its controller in the loop (zeta = {zeta:.4g} N m s/rad, "
          f"{source}):")  # fmt: skip
    shown = r if config.model.top.inertia else None
    print(format_damped(damped, shown, layer=args.layer, n_modes=args.modes), end="")
    if figure is not None:
        from ..plots import mode_shapes, save  # noqa: PLC0415

        band = None
        if config.model.top.inertia:
            top_f = max(2.0 * float(found.frequencies[-1]), 1e-3)
            f = np.linspace(top_f / 2000.0, top_f, 2000)
            band = (f, np.abs(reflection(config.model, values, 2 * np.pi * f, zeta)))
        save(mode_shapes(found, names, n_modes=args.modes, reflection=band), figure, fmt)
        print(f"figure: {figure}")
    return 0


def _damped(config, values: dict[str, float], layer: int):
    """The damped modes of ``config``'s model at ``values``, and the pipe's impedance below the
    top with where it comes from (the first geometry section, or the lumped equivalent)."""
    from ..models.damping import damped_modes, lumped_impedance  # noqa: PLC0415
    from ..models.tuning import pipe_impedance  # noqa: PLC0415

    sections = (config.geometry or {}).get("sections")
    if sections:
        zeta = pipe_impedance(sections[0])
        source = f"I_p sqrt(G rho) of {sections[0].get('name', 'the first section')}"
    else:
        zeta = lumped_impedance(config.model, values)
        source = "sqrt(k_1 J_1) of the lumped string"
    return damped_modes(config.model, values, layer), zeta, source


def _figure_name(text: str) -> tuple[Path, str]:
    """``modes --plot``'s figure file and its format (its suffix), refused in one line before
    any work unless it names a file (not a directory) ending in .png, .pdf or .svg."""
    from ..plots import FORMATS  # noqa: PLC0415

    allowed = ", ".join(f".{f}" for f in FORMATS)
    expects = f"give a figure file such as modes.png (its suffix the format: {allowed})"
    path = Path(text)
    if not text or text.endswith(("/", os.sep)) or path.name in ("", ".", ".."):
        raise ConfigError("--plot", f"{text!r} is not a file name; {expects}")
    if path.is_dir():
        raise ConfigError("--plot", f"{text!r} is a directory; {expects}")
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        said = f"suffix {path.suffix!r}" if path.suffix else "no suffix"
        raise ConfigError("--plot", f"{text!r} has {said}; {expects}")
    return path, fmt
