"""The configuration reference, generated from the declarations (the README's and the site's):
every setting (:mod:`drillmc.settings`), the paper's parameters and their defaults, the model's
sections, and every top's and law's parameters. A test keeps the README's copy current::

    python -c "from drillmc.reference import reference; print(reference())"
"""

from __future__ import annotations

from typing import Any

from .config import DEFAULTS
from .laws import LAWS
from .models.chain import BAND, BIT, LAYERS, TIMES
from .models.sections import SECTION_KEYS
from .schema import PARAMETERS
from .settings import SETTINGS
from .tops import TOPS


def reference() -> str:
    """The configuration reference as Markdown: every section's keys (default, units,
    meaning), the model's sections and every law's and top's parameters."""
    lines = ["| key | default | units | meaning |", "|---|---|---|---|"]
    for s in SETTINGS:
        shown = f"`{s.default!r}`" if not isinstance(s.default, str) else f'`"{s.default}"`'
        allowed = f" (one of {', '.join(repr(c) for c in s.choices)})" if s.choices else ""
        lines.append(f"| `{s.dotted}` | {shown} | {s.units} | {s.meaning}{allowed} |")
    lines += ["", "Parameters (`[parameters]`; each a number, or a distribution table; an entry "
              "here overrides a model section's value of the same name):", "",
              "| parameter | default | units | meaning |", "|---|---|---|---|"]
    seen = set()
    for f in (*PARAMETERS, *(p for p in (*BIT, *BAND, *TIMES))):
        if f.name not in seen:
            seen.add(f.name)
            lines.append(f"| `{f.name}` | {_shown(DEFAULTS['parameters'][f.name])} | {f.units} "
                         f"| {f.long_name} |")  # fmt: skip
    for spec in LAYERS["WOB"]:
        lines.append(f"| `{spec.name}` | `{spec.default!r}` | {spec.units} | {spec.long_name} "
                     "(the field law) |")  # fmt: skip
    lines += ["", "`[string]`: `n`, or per-inertia lists top to bottom, the bit last: `J` "
              "[kg m2] (`J_1` ... `J_N`), `k` [N m/rad] and `c` [N m s/rad] above each "
              "inertia, `d` [N m s/rad] the local damping of the inertias above the bit; or "
              "`[[string.sections]]` of tube with "
              + ", ".join(f"`{key}`" for key in SECTION_KEYS) + " and `bit_inertia` [kg m2].",
              "", "| `[top] kind` | setting | parameter | units | default | meaning |",
              "|---|---|---|---|---|---|"]  # fmt: skip
    for top in TOPS.values():
        for p in top.parameters or ():
            lines.append(f"| `{top.kind}` | `{p.setting}` | `{p.name}` | {p.units} | "
                         f"`{p.default!r}` | {p.long_name} |")  # fmt: skip
    lines += ["", "| `[bit] law` | parameter | units | default | meaning |",
              "|---|---|---|---|---|"]
    for law in LAWS.values():
        if not law.parameters:
            lines.append(f"| `{law.name}` | | | | {law.title} |")
        for p in law.parameters:
            lines.append(f"| `{law.name}` | `{p.name}` | {p.units} | `{p.default!r}` | "
                         f"{p.long_name} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def _shown(value: Any) -> str:
    """A default as the reference shows it: a number, or a truncated normal in brief."""
    if isinstance(value, dict) and value.get("distribution") == "truncnorm":
        lo, hi = value["support"]
        return f"truncnorm {value['mean']:g} ± {value['std']:g} on [{lo:g}, {hi:g}]"
    return f"`{value!r}`"

