"""One table printer for every benchmark: named columns, text or markdown, row by row.

``vsc-force bench`` prints a fixed-width text table; the scripts in ``benchmarks/`` print
markdown tables for the docs, one row as each case finishes. Both describe their columns
once (:class:`Column`) and let :class:`Table` format the header and the rows.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class Column:
    """One column of a table.

    Attributes:
        title: The header.
        key: The row's key, or a function of the row giving the value.
        fmt: ``format`` spec of a number (``".2f"``); other values are printed with str.
        width: Characters of a text-table cell (0: the title's length plus two).
        spread: Key in ``row["spread"]`` of a relative spread printed as ``±N%`` after
            the value.
        align: ``">"`` (right) or ``"<"`` (left) in a text table.
    """

    title: str
    key: str | Callable[[dict], object]
    fmt: str = ""
    width: int = 0
    spread: str | None = None
    align: str = ">"

    def value(self, row: dict) -> object:
        """The cell's value in ``row`` (None when missing)."""
        return self.key(row) if callable(self.key) else row.get(self.key)

    def cell(self, row: dict) -> str:
        """The cell's text: ``-`` for None, the number formatted, the spread appended."""
        value = self.value(row)
        if value is None:
            return "-"
        if isinstance(value, bool) or not isinstance(value, int | float) or not self.fmt:
            text = "yes" if value is True else "no" if value is False else str(value)
        else:
            text = format(value, self.fmt)
        spread = (row.get("spread") or {}).get(self.spread) if self.spread else None
        if spread is not None:
            text += f" ±{100 * spread:.0f}%"
        return text


class Table:
    """A table of :class:`Column` s, formatted as fixed-width text or markdown.

    Args:
        columns: The columns, left to right.
        style: ``"text"`` (aligned, a rule under the header) or ``"markdown"``.
    """

    def __init__(self, columns: Sequence[Column], style: Literal["text", "markdown"] = "text"):
        self.columns = tuple(columns)
        self.style = style

    def _width(self, column: Column) -> int:
        return column.width or len(column.title) + 2

    def _join(self, cells: Sequence[str]) -> str:
        if self.style == "markdown":
            return "| " + " | ".join(cells) + " |"
        return "".join(format(c, f"{col.align}{self._width(col)}")
                       for c, col in zip(cells, self.columns, strict=True))

    def header(self) -> str:
        """The header line(s): the titles and a rule."""
        titles = self._join([c.title for c in self.columns])
        if self.style == "markdown":
            return titles + "\n|" + "---|" * len(self.columns)
        return titles + "\n" + "-" * len(titles)

    def row(self, row: dict) -> str:
        """One row's line."""
        return self._join([c.cell(row) for c in self.columns])

    def note(self, text: str) -> str:
        """A line of text under a row (text: indented; markdown: in the first cell)."""
        if self.style == "markdown":
            return self._join([text, *[""] * (len(self.columns) - 1)])
        return f"{'':<{self._width(self.columns[0])}}  {text}"

    def format(self, rows: Sequence[dict], note_key: str | None = None) -> str:
        """The whole table; ``row[note_key]``, when set, as a note line under its row."""
        lines = [self.header()]
        for r in rows:
            lines.append(self.row(r))
            if note_key and r.get(note_key):
                lines.append(self.note(str(r[note_key])))
        return "\n".join(lines)
