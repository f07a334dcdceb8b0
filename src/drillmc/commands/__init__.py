"""The commands of ``drillmc``, one module each: :mod:`drillmc.cli` parses the command line and
hands the parsed arguments to the command's ``handle(args) -> exit status``. A handler calls the
library and prints what the command says; a user's mistake is raised as a
:class:`~drillmc.errors.DrillmcError`, which the command line turns into one line and exit 2.
Heavy modules (numba, scipy, h5py) are imported inside the handlers, so ``drillmc --help``
stays fast."""
