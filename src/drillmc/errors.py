"""The exceptions drillmc raises for a user's mistake (as opposed to a bug).

The library names what is wrong by its *setting*, never by a command-line option: the keyword
argument of the function that was given it (``window``, ``overrides``, ``force``; ``names`` of
:func:`drillmc.calibration.problem`, the parameters fitted), or a configuration's dotted key
(``parameters.T_cb1.support``). A :class:`ConfigError` is keyed by the setting (``str()``:
``"names: 'x' cannot be fitted; ..."``). A message that refers to another setting writes it
in braces, ``{force}``, and lists it in ``refers``::

    StoreError(f"{str(path)!r} exists; give {{force}} to replace it", refers=("force",))

``str()`` shows each reference as the setting's bare name (``give force to replace it``);
:meth:`DrillmcError.render` shows the same error through a table of names, which the command
line gives as each setting's option (:data:`drillmc.commands.common.FLAGS`: ``force`` as
``--force``, ``overrides`` as ``--set``, ``names`` as ``--fit``), so that there it reads
``give --force to replace it``. Only the settings in ``refers`` are replaced: braces in a
file's name or in a value a message shows are left as they are. An error that embeds
another's message passes its ``refers`` on.

The command line turns any :class:`DrillmcError` into one line on stderr and exit status 2;
any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

from collections.abc import Mapping


class DrillmcError(Exception):
    """A problem with what the user asked for: bad input, a missing or incomplete file.

    Parameters
    ----------
    message
        What is wrong and what is allowed; a setting it refers to is written ``{name}``.
    refers
        The settings ``message`` refers to (each ``{name}`` in it), in any order.
    """

    def __init__(self, message: str = "", *, refers: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.message = message
        self.refers = tuple(refers)

    def render(self, names: Mapping[str, str] | None = None) -> str:
        """The error in one line, each setting it names shown as ``names`` gives it (the
        command line's options), else by its own name: what ``str()`` is without ``names``."""
        return _named(self.message, self.refers, names or {})

    def __str__(self) -> str:
        return self.render()


class ConfigError(DrillmcError):
    """A setting is wrong.

    Parameters
    ----------
    key
        The setting: a keyword argument's name (``"window"``) or the dotted key path of a
        configuration's setting, e.g. ``"parameters.T_cb1.support"``.
    message
        What is wrong and what is allowed; another setting it refers to is written ``{name}``.
    refers
        The settings ``message`` refers to.

    Attributes
    ----------
    setting, message
        ``key`` and ``message`` as given; ``str()`` is ``f"{setting}: {message}"`` (each
        reference shown by its setting's name).
    """

    def __init__(self, key: str, message: str, *, refers: tuple[str, ...] = ()) -> None:
        super().__init__(message, refers=refers)
        self.setting = key
        self.args = (key, message)

    @property
    def key(self) -> str:
        """The setting, :attr:`setting` by the name of the constructor's argument."""
        return self.setting

    def render(self, names: Mapping[str, str] | None = None) -> str:
        names = names or {}
        return f"{names.get(self.setting, self.setting)}: {super().render(names)}"


class StoreError(DrillmcError):
    """An output or result file cannot be written or read as asked."""


def _named(message: str, refers: tuple[str, ...], names: Mapping[str, str]) -> str:
    """``message`` with each ``{setting}`` of ``refers`` replaced by its name in ``names``
    (else the setting's own)."""
    for setting in refers:
        message = message.replace("{" + setting + "}", names.get(setting, setting))
    return message
