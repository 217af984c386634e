"""The ``cabctl`` command line: a thin layer over the library (entry: :func:`main`)."""

from cabctl.cli.app import main

__all__ = ["main"]
