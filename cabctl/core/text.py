"""Plain-text tables: the one formatter behind every table the command line prints.

A table is a sequence of :class:`Column` (title, width, alignment, cell format, the text
before the column) and rows of values, one value per column. :func:`format_table` lays it
out as lines of text: an optional title, the header (one line per title line), an optional
rule and the rows. Widths count characters (code points), not bytes.

Example: a title, a left-aligned name and two right-aligned numbers under a dashed rule as
long as the header::

    >>> from cabctl.core.text import Column, format_table
    >>> print(format_table(
    ...     [Column("law", 8), Column("roll [deg]", 11, ">", ".3f"),
    ...      Column("raised", 8, ">", ".0%")],
    ...     [("passive", 1.2345, 0.0), ("skyhook", 0.5, 0.25)],
    ...     title="parametric roll", rule="header"))
    parametric roll
    law      roll [deg]  raised
    ---------------------------
    passive       1.234      0%
    skyhook       0.500     25%
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from cabctl.core.errors import ParameterError
from cabctl.core.validation import check_choice

__all__ = ["ALIGNMENTS", "RULES", "Column", "format_table"]

#: Alignments of a cell within its column: left, right, centred (``str.format`` notation).
ALIGNMENTS = ("<", ">", "^")
#: Rule lines below the header: as long as the longest header line, or one dash run per
#: column with the column gaps left blank.
RULES = ("header", "columns")


@dataclass(frozen=True)
class Column:
    """One column of a text table.

    Parameters
    ----------
    title : str or sequence of str, optional
        Header text; one string per header line (a ``"\\n"`` in a string also starts a new
        line). Columns with fewer lines than the table's header are blank below.
    width : int or None, optional
        Minimum width [characters]; a longer cell or title is never cut. ``None`` (default):
        the widest of the title lines and the cells. ``0``: no padding at all (a ragged
        last column).
    align : {"<", ">", "^"}, optional
        Alignment of the cells and the title within the width: left (default), right,
        centred.
    fmt : str or callable, optional
        Cell format: a format specification for ``format(value, fmt)`` (``".3f"``,
        ``"+.1f"``, ``".0%"``; default ``""``, the value as text), or a function of the value
        returning its text.
    missing : str, optional
        Text of a ``None`` value (default ``"-"``); ``fmt`` is not applied to it.
    gap : str or None, optional
        Text between the previous column and this one; ``None`` (default): the table's
        ``sep`` (nothing before the first column).

    Raises
    ------
    ParameterError
        For an unknown alignment or a negative or non-integer width.
    """

    title: str | Sequence[str] = ""
    width: int | None = None
    align: str = "<"
    fmt: str | Callable[[Any], str] = ""
    missing: str = "-"
    gap: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "align", check_choice("align", self.align, ALIGNMENTS))
        if self.width is not None and (
            isinstance(self.width, bool) or not isinstance(self.width, int) or self.width < 0
        ):
            raise ParameterError(
                f"width = {self.width!r} [characters]: expected None or an integer >= 0"
            )
        if not (isinstance(self.fmt, str) or callable(self.fmt)):
            raise ParameterError(
                f"fmt = {self.fmt!r}: expected a format specification or a function"
            )

    @property
    def title_lines(self) -> tuple[str, ...]:
        """The title, one string per header line."""
        parts = [self.title] if isinstance(self.title, str) else list(self.title)
        return tuple(line for part in parts for line in str(part).split("\n"))

    def cell(self, value) -> str:
        """The text of one value, before padding."""
        if value is None:
            return self.missing
        if callable(self.fmt):
            return str(self.fmt(value))
        return format(value, self.fmt)

    def pad(self, text: str, width: int) -> str:
        """``text`` aligned within ``width`` [characters]."""
        return f"{text:{self.align}{width}}" if width else text


def format_table(
    columns: Sequence[Column],
    rows: Sequence[Sequence],
    *,
    title: str | Sequence[str] | None = None,
    sep: str = "",
    rule: str | None = None,
    rule_char: str = "-",
    header: bool = True,
    strip: bool = False,
) -> str:
    """Lay out a text table.

    Parameters
    ----------
    columns : sequence of Column
        The columns, left to right.
    rows : sequence of sequence
        One value per column in each row; formatted by the column's ``fmt``.
    title : str or sequence of str, optional
        Line(s) printed above the header, as given.
    sep : str, optional
        Text between columns that do not set their own ``gap`` (default ``""``).
    rule : {None, "header", "columns"}, optional
        A rule below the header: ``"header"``, ``rule_char`` repeated to the length of the
        longest header line; ``"columns"``, one run per column, as wide as the column,
        the gaps between columns kept blank. ``None`` (default): no rule.
    rule_char : str, optional
        Character of the rule (default ``"-"``).
    header : bool, optional
        Print the column titles (default ``True``).
    strip : bool, optional
        Remove trailing blanks from the header, rule and row lines (default ``False``).

    Returns
    -------
    str
        The lines of the table joined by ``"\\n"``, without a final newline.

    Raises
    ------
    ParameterError
        If a row does not have one value per column, or ``rule`` is unknown.
    """
    columns = tuple(columns)
    if not columns or not all(isinstance(c, Column) for c in columns):
        raise ParameterError(f"columns = {columns!r}: expected one or more Column")
    if rule is not None:
        rule = check_choice("rule", rule, RULES)
    cells = []
    for i, row in enumerate(rows):
        row = tuple(row)
        if len(row) != len(columns):
            raise ParameterError(
                f"rows[{i}]: {len(row)} values for {len(columns)} columns; "
                "expected one value per column"
            )
        cells.append([c.cell(v) for c, v in zip(columns, row, strict=True)])
    titles = [c.title_lines for c in columns] if header else [() for _ in columns]
    n_head = max(len(t) for t in titles)
    titles = [t + ("",) * (n_head - len(t)) for t in titles]
    widths = []
    for j, c in enumerate(columns):
        if c.width is not None:
            widths.append(c.width)
        else:
            widths.append(max((len(s) for s in (*titles[j], *(r[j] for r in cells))), default=0))
    gaps = [(c.gap if c.gap is not None else (sep if j else "")) for j, c in enumerate(columns)]

    def line(texts) -> str:
        text = "".join(
            g + c.pad(t, w) for g, c, t, w in zip(gaps, columns, texts, widths, strict=True)
        )
        return text.rstrip() if strip else text

    head = [line([t[k] for t in titles]) for k in range(n_head)]
    lines = [] if title is None else [title] if isinstance(title, str) else list(title)
    lines += head
    if rule == "header":
        lines.append(rule_char * max((len(h) for h in head), default=0))
    elif rule == "columns":
        text = "".join(" " * len(g) + rule_char * w for g, w in zip(gaps, widths, strict=True))
        lines.append(text.rstrip() if strip else text)
    lines += [line(r) for r in cells]
    return "\n".join(lines)
