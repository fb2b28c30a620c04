"""Numbers as the docs print them: the interval a printed number stands for, and the README's Results table.

A number the docs print with some digits is held by the tests to those digits: ``"7.4e-5"``
stands for every value that prints so, 7.35e-5 <= x < 7.45e-5 (half a unit of the last digit
either side), no more. The README's Results table is read from README.md itself, so a test
checks what the page says today, not a copy of it.
"""
from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def printed_interval(text: str) -> tuple[float, float]:
    """The values that print as ``text``: ``(low, high)``, low <= x < high, half a unit of its last digit each side."""
    text = text.strip()
    if not re.fullmatch(r"[-+]?\d+(\.\d+)?([eE][-+]?\d+)?", text):
        raise ValueError(f"{text!r} is not a printed number")
    mantissa, _, exponent = text.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    half = 0.5 * 10.0 ** (int(exponent or 0) - decimals)
    value = float(text)
    return value - half, value + half


def is_printed_as(value: float, text: str) -> bool:
    """Whether ``value`` lies in the interval of the printed ``text`` (see :func:`printed_interval`)."""
    low, high = printed_interval(text)
    return low <= value < high


def _cells(line: str) -> list[str]:
    """The cells of a Markdown table row, ``\\|`` (an escaped bar) kept as ``|`` inside its cell."""
    inner = line.strip().removeprefix("|").removesuffix("|")
    return [cell.strip().replace("\\|", "|") for cell in re.split(r"(?<!\\)\|", inner)]


def results_table(readme: Path = README) -> tuple[list[str], list[list[str]]]:
    """The header and the rows of the first table in the README's ``## Results`` section."""
    text = Path(readme).read_text(encoding="utf-8")
    match = re.search(r"^## Results\n(.*?)(?=^## |\Z)", text, flags=re.M | re.S)
    if match is None:
        raise LookupError(f"{readme} has no '## Results' section")
    lines = [line for line in match.group(1).splitlines() if line.startswith("|")]
    if len(lines) < 3:
        raise LookupError(f"{readme}: no table in its Results section")
    header, rows = _cells(lines[0]), [_cells(line) for line in lines[2:]]
    return header, rows


def results_cell(row_start, column_start: str, readme: Path = README) -> str:
    """The cell of the Results table in the row that ``row_start`` names and the column whose header starts
    with ``column_start``. ``row_start`` is the start of the row's first cell, or a tuple of the starts of
    its first cells (the figure and what the paper shows): rows may be added, removed or moved around it,
    only the one named counts.

    Raises
    ------
    LookupError
        If no row, or more than one, is so named, or no column, or more than one, starts so.
    """
    starts = (row_start,) if isinstance(row_start, str) else tuple(row_start)
    header, rows = results_table(readme)
    columns = [i for i, name in enumerate(header) if name.startswith(column_start)]
    matching = [row for row in rows if len(row) >= len(starts) and all(c.startswith(s) for c, s in zip(row, starts))]
    if len(columns) != 1:
        raise LookupError(f"README Results table: {len(columns)} columns start with {column_start!r}: {header}")
    if len(matching) != 1:
        raise LookupError(f"README Results table: {len(matching)} rows start with {starts!r}")
    return matching[0][columns[0]]
