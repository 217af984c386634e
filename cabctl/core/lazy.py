"""Packages whose public names load their modules on first use.

``import cabctl.cab.ranges`` runs ``cabctl/cab/__init__.py`` first; were that file to
import every module of the package, the command line's ``--help`` would load numpy and
CasADi. A package instead lists its public names and the module of each
(``{"CabParams": "cabctl.cab.params"}``) and gets them by :func:`lazy_exports` (PEP 562):
``from cabctl.cab import CabParams`` and ``cabctl.cab.CabParams`` work as usual, and load
``cabctl.cab.params`` then.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable, Callable]:
    """The module ``__getattr__`` and ``__dir__`` of ``package`` for ``exports`` (public
    name -> the module that defines it)."""

    def __getattr__(name: str):  # noqa: N807 -- the module hook of PEP 562
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)  # found directly from now on
        return value

    def __dir__() -> list[str]:  # noqa: N807
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__
