"""The documentation's references, generated from the code so that they cannot drift from it:
the configuration reference from the declarations (every setting, :mod:`drillmc.settings`; the
paper's parameters and their defaults; the model's sections; every top's and law's parameters;
the ``[sensors]`` table, every reading and instrument of :mod:`drillmc.sensors`' registries and
each instrument's channel parameters), and the command reference from ``drillmc``'s argument
parser (:func:`commands`). The docs build (``docs/gen/pages.py``) puts both into the site;
``tests/test_docs.py`` checks that every key and every command is there::

    python -c "from drillmc.reference import reference; print(reference())"
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

from .config import DEFAULTS
from .laws import LAWS
from .models.chain import BAND, BIT, LAYERS, TIMES
from .models.sections import SECTION_KEYS
from .models.tuning import tunable
from .schema import PARAMETERS
from .sensors import INSTRUMENTS, KEYS, READINGS, Sensors
from .settings import SETTINGS
from .tops import TOPS


def reference() -> str:
    """The configuration reference as Markdown: every section's keys (default, units,
    meaning), the model's sections, every law's and top's parameters and the ``[sensors]``
    table (:func:`sensors_reference`)."""
    lines = ["| key | default | units | meaning |", "|---|---|---|---|"]
    for s in SETTINGS:
        shown = f"`{s.default!r}`" if not isinstance(s.default, str) else f'`"{s.default}"`'
        allowed = f" (one of {', '.join(repr(c) for c in s.choices)})" if s.choices else ""
        lines.append(f"| `{s.dotted}` | {shown} | {s.units} | {s.meaning}{allowed} |")
    lines += [
        "",
        "Parameters (`[parameters]`; each a number, or a distribution table; an entry "
        "here overrides a model section's value of the same name):",
        "",
        "| parameter | default | units | meaning |",
        "|---|---|---|---|",
    ]
    seen = set()
    for f in (*PARAMETERS, *(p for p in (*BIT, *BAND, *TIMES))):
        if f.name not in seen:
            seen.add(f.name)
            lines.append(
                f"| `{f.name}` | {_shown(DEFAULTS['parameters'][f.name])} | {f.units} "
                f"| {f.long_name} |"
            )
    for spec in LAYERS["WOB"]:
        lines.append(
            f"| `{spec.name}` | `{spec.default!r}` | {spec.units} | {spec.long_name} "
            "(the field law) |"
        )
    lines += [
        "",
        "`[string]`: `n`, or per-inertia lists top to bottom, the bit last: `J` "
        "[kg m2] (`J_1` ... `J_N`), `k` [N m/rad] and `c` [N m s/rad] above each "
        "inertia, `d` [N m s/rad] the local damping of the inertias above the bit; or "
        "`[[string.sections]]` of tube with "
        + ", ".join(f"`{key}`" for key in SECTION_KEYS)
        + " and `bit_inertia` [kg m2].",
        "",
        "| `[top] kind` | setting | parameter | units | default | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for top in TOPS.values():
        for p in top.parameters or ():
            lines.append(
                f"| `{top.kind}` | `{p.setting}` | `{p.name}` | {p.units} | "
                f"`{p.default!r}` | {p.long_name} |"
            )
    tunable_kinds = ", ".join(f"`{kind}`" for kind, top in TOPS.items() if tunable(top))
    lines += [
        "",
        f"`[top] tune` ({tunable_kinds}): the speed controller's gains from the string, "
        'replacing any given: `"impedance"` (`k_p = zeta`, `k_i = omega_1^2 (J - J_c)`, '
        "`omega_1` the string's lowest mode with the top clamped; a `z_torque` takes `zeta` "
        'too) or `"stiff"` (`k_p = 50 zeta`, `k_i = (5 s^-2) J`); `zeta` is the pipe\'s '
        "characteristic impedance below the top, `I_p sqrt(G rho)` of the first geometry "
        "section, or `sqrt(k_1 J_1)` of a string given as lists ([Specification](../spec.md) "
        'section 10); `"none"`: the gains as given.',
        "",
        "`[top.kinds.KIND]`: a kind's own settings (any of its keys above, and its own `tune`), "
        "applied over `[top]`'s wherever that kind is the top: a run of it, a `top.kind` set "
        "on the command line, the cells of a grid over `top.kind` "
        "([maps that compare controllers](../how-to/studies.md#maps-that-compare-controllers)).",
        "",
        "| `[bit] law` | parameter | units | default | meaning |",
        "|---|---|---|---|---|",
    ]
    for law in LAWS.values():
        if not law.parameters:
            lines.append(f"| `{law.name}` | | | | {law.title} |")
        for p in law.parameters:
            lines.append(
                f"| `{law.name}` | `{p.name}` | {p.units} | `{p.default!r}` | {p.long_name} |"
            )
    return "\n".join(lines) + "\n\n" + sensors_reference()


def sensors_reference() -> str:
    """The ``[sensors]`` table as Markdown, from :mod:`drillmc.sensors`' registries: its keys,
    every reading of the torque channel (:data:`~drillmc.sensors.READINGS`) and every
    instrument (:data:`~drillmc.sensors.INSTRUMENTS`) with its equation, and each instrument's
    channel parameters (units, default, meaning, the bounds a calibration searches them
    within)."""
    default = Sensors()
    defaults = {"torque": default.torque.name, "instrument": default.instrument.name}
    allowed = {"torque": READINGS, "instrument": INSTRUMENTS}
    lines = [
        "`[sensors]`: what a record's channels report of the model ([specification]"
        "(../spec.md) section 9), read by `drillmc calibrate` alone (a run ignores it). "
        "A channel parameter is fixed here or fitted by `--fit` (by default every "
        "parameter of the instrument is fitted).",
        "",
        "| key | default | meaning |",
        "|---|---|---|",
    ]
    for key, meaning in KEYS.items():
        choices = ", ".join(f'`"{name}"`' for name in allowed[key])
        lines.append(f'| `sensors.{key}` | `"{defaults[key]}"` | {meaning} (one of {choices}) |')
    lines += [
        "",
        "| `[sensors] torque` | the torque channel reports | equation |",
        "|---|---|---|",
    ]
    for r in READINGS.values():
        lines.append(f"| `{r.name}` | {r.title} | `{r.equation}` |")
    lines += ["", "| `[sensors] instrument` | what it is | equation |", "|---|---|---|"]
    for i in INSTRUMENTS.values():
        lines.append(f"| `{i.name}` | {i.title} | `{i.equation}` |")
    lines += [
        "",
        "Each instrument's parameters, one value a channel (`<parameter>_torque`, "
        "`<parameter>_speed`):",
        "",
        "| `[sensors] instrument` | parameter | units | default | fitted within | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for i in INSTRUMENTS.values():
        sensors = Sensors(instrument=i)
        for p in i.channel_parameters():
            lo, hi = sensors.bounds(p.name)
            scale = " (log)" if sensors.log_scale(p.name) else ""
            lines.append(
                f"| `{i.name}` | `{p.name}` | {p.units} | `{p.default!r}` | "
                f"{lo:g} .. {hi:g}{scale} | {p.long_name} |"
            )
    return "\n".join(lines) + "\n"


def _shown(value: Any) -> str:
    """A default as the reference shows it: a number, or a truncated normal in brief."""
    if isinstance(value, dict) and value.get("distribution") == "truncnorm":
        lo, hi = value["support"]
        return f"truncnorm {value['mean']:g} ± {value['std']:g} on [{lo:g}, {hi:g}]"
    return f"`{value!r}`"


@dataclass(frozen=True)
class Command:
    """One ``drillmc`` command, as its argument parser declares it.

    Attributes
    ----------
    name
        ``drillmc <name>``.
    summary
        The one line ``drillmc --help`` lists it with.
    parser
        Its subparser.
    """

    name: str
    summary: str
    parser: argparse.ArgumentParser

    @property
    def options(self) -> tuple[str, ...]:
        """Every option string (``-o``, ``--output``, ...) and positional name it takes."""
        names: list[str] = []
        for action in self.parser._actions:
            names += action.option_strings or [action.dest]
        return tuple(names)


def commands(parser: argparse.ArgumentParser | None = None) -> tuple[Command, ...]:
    """Every subcommand of ``parser`` (default: :func:`drillmc.cli.build_parser`), in the order
    it declares them: a command added to the parser is in the documentation by that alone."""
    if parser is None:
        from .cli import build_parser  # noqa: PLC0415

        parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    summaries = {c.dest: c.help or "" for c in sub._choices_actions}
    return tuple(Command(name, summaries.get(name, ""), p) for name, p in sub.choices.items())


def command_reference(command: Command, width: int = 88) -> str:
    """A command's reference as Markdown: its usage, its description and a table of its
    arguments (name, value, default, meaning), every word of it from the parser."""
    parser = command.parser
    usage = argparse.HelpFormatter(parser.prog, width=width)
    usage.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups, prefix="")
    expand = parser._get_formatter()._expand_help  # "%(default)s", "%%" as --help shows them
    lines = ["```text", usage.format_help().strip("\n"), "```", ""]
    if parser.description:
        lines += [_cell(parser.description, table=False), ""]
    lines += ["| argument | value | default | meaning |", "|---|---|---|---|"]
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        names = ", ".join(f"`{n}`" for n in action.option_strings) or f"`{action.dest}`"
        value = _metavar(action)
        default = action.default
        hidden = (
            default is None
            or default is False
            or default == []
            or default == argparse.SUPPRESS
            or not action.option_strings
        )
        shown = "" if hidden else f"`{default}`"
        meaning = _cell(expand(action)) if action.help else ""
        if action.choices and not isinstance(action, argparse._SubParsersAction):
            meaning += f" (one of {', '.join(f'`{c}`' for c in action.choices)})"
        if action.required and action.option_strings:
            meaning += " (required)"
        lines.append(f"| {names} | {value} | {shown} | {meaning} |")
    return "\n".join(lines) + "\n"


def _metavar(action: argparse.Action) -> str:
    """What an argument's value looks like, as ``--help`` shows it (empty for a flag)."""
    if action.nargs == 0 or (action.metavar is None and not action.option_strings):
        return ""
    if action.metavar is None and action.choices:
        return "`{" + ",".join(str(c) for c in action.choices) + "}`"
    metavar = action.metavar or action.dest.upper()
    parts = (
        metavar
        if isinstance(metavar, tuple)
        else (metavar,) * (action.nargs if isinstance(action.nargs, int) else 1)
    )
    shown = " ".join(str(p) for p in parts)
    if action.nargs in ("*", "+"):
        shown += " ..."
    return f"`{shown}`"


def _cell(text: str, *, table: bool = True) -> str:
    """Help text as Markdown: angle brackets shown, not taken for HTML; in a table, ``|``
    escaped and on one line."""
    text = " ".join(text.split()).replace("<", "&lt;").replace(">", "&gt;")
    return text.replace("|", "\\|") if table else text
