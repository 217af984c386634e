"""Reading the files a user gives: regular UTF-8 text files of bounded size."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from cabctl.core.errors import ParameterError
from cabctl.core.validation import short_repr

__all__ = ["MAX_FILE_BYTES", "read_parameter_file"]

#: Largest parameter file read [bytes] (a cab takes ~3 KiB, a spring table less).
MAX_FILE_BYTES = 1 << 20


def read_parameter_file(path: Path) -> str:
    """The text of parameter file ``path``: a regular file of UTF-8 text, size-capped.

    Opened without blocking (a FIFO must not hang the reader) and checked with ``fstat``
    on the open file, so what is checked is what is read.
    """
    where = f"cannot read parameter file {short_repr(str(path))}"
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
            f"{where}: larger than {MAX_FILE_BYTES >> 20} MiB (a cab's parameters take about 3 KiB)"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(
            f"{where}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start})"
        ) from None
    return text.removeprefix("\ufeff")  # a byte-order mark, as some editors write
