"""Reading the files a user gives: regular UTF-8 text files of bounded size, and TOML of
bounded nesting."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from cabctl.core.errors import ParameterError
from cabctl.core.validation import short_repr

__all__ = ["MAX_DEPTH", "MAX_FILE_BYTES", "read_parameter_file", "read_toml_file", "toml_depth"]

#: Largest parameter file read [bytes] (a cab takes ~3 KiB, a spring table less).
MAX_FILE_BYTES = 1 << 20
#: Deepest nesting of tables and arrays accepted in a TOML file [-] (a cab's parameters nest
#: 4, a sweep spec 4).
MAX_DEPTH = 8


def read_parameter_file(path: Path, what: str = "parameter file") -> str:
    """The text of parameter file ``path``: a regular file of UTF-8 text, size-capped.

    Opened without blocking (a FIFO must not hang the reader) and checked with ``fstat``
    on the open file, so what is checked is what is read.
    """
    where = f"cannot read {what} {short_repr(str(path))}"
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise ParameterError(f"{where}: {exc.strerror}") from None
    except ValueError as exc:  # an embedded NUL character
        raise ParameterError(f"{where}: {exc}") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = (
                "a directory"
                if stat.S_ISDIR(mode)
                else "a FIFO"
                if stat.S_ISFIFO(mode)
                else "a device"
                if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
                else "a socket"
                if stat.S_ISSOCK(mode)
                else "a special file"
            )
            raise ParameterError(f"{where}: not a regular file ({kind})")
        with os.fdopen(fd, "rb", closefd=False) as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ParameterError(f"{where}: {exc.strerror}") from None
    finally:
        os.close(fd)
    if len(data) > MAX_FILE_BYTES:
        raise ParameterError(
            f"{where}: larger than {MAX_FILE_BYTES >> 20} MiB (a cab's parameters take "
            "about 3 KiB, a sweep spec less)"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(
            f"{where}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start})"
        ) from None
    return text.removeprefix("\ufeff")  # a byte-order mark, as some editors write


def read_toml_file(
    path: Path, what: str = "parameter file", nesting: str = "a cab's parameters nest 4"
) -> dict:
    """The parsed TOML of ``path`` (read by :func:`read_parameter_file`), nested at most
    :data:`MAX_DEPTH` levels deep; every failure a :class:`ParameterError` naming the file."""
    import tomllib  # here: the command line's first import does not load it

    text = read_parameter_file(path, what)
    too_deep = (
        f"{path}: invalid {what}: tables and arrays nested more than {MAX_DEPTH} levels deep "
        f"({nesting})"
    )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: invalid TOML: {exc}") from None
    except RecursionError:
        raise ParameterError(too_deep) from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise ParameterError(f"{path}: invalid TOML: {' '.join(str(exc).split())}") from None
    if toml_depth(data) > MAX_DEPTH:
        raise ParameterError(too_deep)
    return data


def toml_depth(data) -> int:
    """Nesting depth of parsed TOML (tables and arrays), without recursion; the walk stops
    once it is deeper than :data:`MAX_DEPTH`."""
    deepest, stack = 0, [(data, 1)]
    while stack:
        node, level = stack.pop()
        deepest = max(deepest, level)
        if level > MAX_DEPTH:
            break  # deep enough to reject; no need to walk the rest
        children = node.values() if isinstance(node, dict) else node
        stack.extend((c, level + 1) for c in children if isinstance(c, dict | list))
    return deepest
