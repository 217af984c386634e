"""The commands of ``cabctl``, one module each (``stability`` and ``frequency-response``
share :mod:`cabctl.cli.commands.floquet`).

A command is a function ``cmd_<name>(args, out)`` returning its JSON document and its text;
it writes its files through ``out`` (a :class:`cabctl.cli.output.Output`). Each module
imports its libraries at its top; :func:`load` imports the one module a run needs, after
the entry point (:mod:`cabctl.cli`) has installed its signal handlers.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

__all__ = ["COMMANDS", "load"]

#: Command name -> the module of this package that defines ``cmd_<name>``.
COMMANDS = {
    "params": "params",
    "modes": "modes",
    "ratios": "ratios",
    "bode": "bode",
    "poles": "poles",
    "simulate": "simulate",
    "classify": "classify",
    "suppress": "suppress",
    "locus": "locus",
    "stability": "floquet",
    "frequency-response": "floquet",
    "sweep": "sweep",
    "tune": "tune",
    "study": "study",
    "laws": "laws",
    "cache": "cache",
}


def load(command: str) -> Callable:
    """The function of ``command`` (a key of :data:`COMMANDS`), importing its module."""
    # lazily, by name: the command modules import numpy, CasADi, python-control, scipy and
    # matplotlib between them (all of them: 4.5 s against 0.6 s for `modes` alone, on two
    # busy cores). So `cabctl --help` loads 100 modules, no numpy, and `cabctl modes` the
    # same 234 as before the split; median of 9 interleaved runs, before -> after:
    # --help 0.086 -> 0.078 s, modes 0.264 -> 0.251 s.
    module = importlib.import_module(f"{__name__}.{COMMANDS[command]}")
    return getattr(module, "cmd_" + command.replace("-", "_"))
