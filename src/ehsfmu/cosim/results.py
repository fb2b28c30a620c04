"""Where a co-simulation's rows go: in memory, or streamed to a CSV or Parquet file.

The master fills a block of rows (``time`` and every connector at every communication
point) and hands each full block to its sinks, so memory is bounded by the block, not
by the run. A sink has ``open(columns)``, ``consume(steps, rows)`` (``steps`` are the
communication-point indices ``k`` of ``rows``) and ``close()``; the master closes the
sinks also when a run fails or is interrupted, after handing over the rows it has, so a
file always ends with the last complete row.

Recording every ``every``-th communication point (``--output-interval``) is the sinks'
business (:class:`Decimated`); sinks that summarise a run (metrics) see every step.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["ArraySink", "ColumnSink", "CsvSink", "RowText", "ParquetSink", "Decimated", "file_sink", "write_csv",
           "structured"]


def structured(plain: np.ndarray, columns: list[str]) -> np.ndarray:
    """A structured array with fields ``columns`` viewing the 2-D float array ``plain``."""
    dtype = [(c, "f8") for c in columns]
    return np.ascontiguousarray(plain).view(dtype).reshape(len(plain))


class ArraySink:
    """Keeps the rows in memory; :attr:`result` is the structured array of every row consumed.

    ``capacity``: the number of rows the run will give, if known: they then go straight into one
    array allocated at :meth:`open` (no list of blocks to join at the end); more rows still fit.
    """

    def __init__(self, capacity: int | None = None):
        self.capacity = capacity

    def open(self, columns: list[str]) -> None:
        self.columns, self._blocks = list(columns), []
        self._rows = np.empty((self.capacity, len(columns))) if self.capacity else None
        self._filled = 0

    def consume(self, steps: np.ndarray, rows: np.ndarray) -> None:
        if self._rows is not None and self._filled + len(rows) <= len(self._rows):
            self._rows[self._filled:self._filled + len(rows)] = rows
            self._filled += len(rows)
        else:
            self._blocks.append(rows.copy())

    def close(self) -> None:
        pass

    @property
    def result(self) -> np.ndarray:
        parts = ([self._rows[:self._filled]] if self._rows is not None else []) + self._blocks
        if not parts:
            plain = np.zeros((0, len(self.columns)))
        else:
            plain = parts[0] if len(parts) == 1 else np.concatenate(parts)
        return structured(plain, self.columns)


class ColumnSink:
    """Keeps the columns ``names`` of every row consumed, each as one contiguous array (:attr:`values`).

    For a run that needs a few signals whole and nothing else (a study's metrics, a figure's
    curves): recording every connector of 1e5 rows costs about as much as the stepping.
    ``capacity``: the number of rows the run gives (:attr:`~ehsfmu.cosim.master.TimeGrid.n` + 1).
    """

    def __init__(self, names, capacity: int):
        self.names, self._capacity = tuple(names), int(capacity)
        self._data, self._filled = np.empty((len(self.names), 0)), 0  # no rows: a run that failed before any

    def open(self, columns) -> None:
        missing = [name for name in self.names if name not in columns]
        if missing:
            raise ValueError(f"no column {', '.join(missing)} in this run")
        self._index = [list(columns).index(name) for name in self.names]
        self._data = np.empty((len(self.names), self._capacity))
        self._filled = 0

    def consume(self, steps, rows) -> None:
        self._data[:, self._filled:self._filled + len(rows)] = rows[:, self._index].T
        self._filled += len(rows)

    def close(self) -> None:
        pass

    @property
    def values(self) -> tuple:
        """One array per name, of the rows consumed (up to a failure, if the run failed)."""
        return tuple(self._data[:, :self._filled])


class CsvSink:
    """Streams rows to a CSV file: header ``time,component.connector,...``, every value as ``"%.17g" % value``
    (negative zero as ``0``).

    Seventeen significant digits read back to the same double. The text is made by the compiled
    formatter of ``rowtext.c`` where the compiled library exists (the same bytes, tested), else by
    Python's ``%`` formatting.
    """

    def __init__(self, path):
        self.path = Path(path)
        self.rows = 0

    def open(self, columns: list[str]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._file.write((",".join(columns) + "\n").encode())
        self._text = RowText.create()

    def consume(self, steps: np.ndarray, rows: np.ndarray) -> None:
        if len(rows):
            # one write per block: the text of a row is written whole or not at all
            self._file.write(self._text.format(rows))
            self.rows += len(rows)

    def close(self) -> None:
        self._file.close()


def _powers_of_ten(first: int, last: int):
    """``10^k = (high 2^64 + low) 2^shift`` with ``2^127 <= high 2^64 + low < 2^128``, rounded down, exactly."""
    highs, lows, shifts = [], [], []
    for k in range(first, last + 1):
        if k >= 0:
            value = 10 ** k
            shift = value.bit_length() - 128
            mantissa = value >> shift if shift >= 0 else value << -shift
        else:
            shift = -((10 ** -k).bit_length() + 127)  # 2^-shift / 10^-k lies in [2^127, 2^128)
            mantissa = (1 << -shift) // 10 ** -k
            if mantissa >= 1 << 128:
                mantissa, shift = mantissa >> 1, shift + 1
        highs.append(mantissa >> 64)
        lows.append(mantissa & (2 ** 64 - 1))
        shifts.append(shift)
    return highs, lows, shifts


class RowText:
    """Rows of doubles as CSV lines, ``"%.17g"`` each: compiled (``rowtext.c``) or, without it, in Python."""

    FIRST_POWER, LAST_POWER = -300, 345  # 10^k for the decimal exponents of every double
    _shared: list = []

    def __init__(self, lib=None):
        self.lib = lib
        if lib is not None:
            import ctypes

            highs, lows, shifts = _powers_of_ten(self.FIRST_POWER, self.LAST_POWER)
            n = len(highs)

            class Powers(ctypes.Structure):
                _fields_ = [("high", ctypes.POINTER(ctypes.c_uint64)), ("low", ctypes.POINTER(ctypes.c_uint64)),
                            ("shift", ctypes.POINTER(ctypes.c_int)), ("first_power", ctypes.c_int),
                            ("n", ctypes.c_int)]

            self._arrays = ((ctypes.c_uint64 * n)(*highs), (ctypes.c_uint64 * n)(*lows), (ctypes.c_int * n)(*shifts))
            self._powers = Powers(*self._arrays, self.FIRST_POWER, n)
            self._powers_address = ctypes.addressof(self._powers)
        self._buffer = bytearray()

    @classmethod
    def create(cls) -> "RowText":
        """The formatter of this process: the compiled one, or Python's where there is no C compiler.

        Raises :class:`ehsfmu.cosim.stepper.CompileError` where a compiler exists and ``rowtext.c``
        (or ``stepper.c``, the same library) does not compile with it: no silent fall-back.
        """
        if not cls._shared:
            from . import stepper

            cls._shared.append(cls(stepper.library()))
        return cls._shared[0]

    def format(self, rows: np.ndarray):
        """The CSV lines of the 2-D float64 array ``rows`` (bytes, or a view valid until the next call)."""
        rows = np.ascontiguousarray(rows, dtype=np.float64)
        n_rows, n_columns = rows.shape
        if self.lib is None:
            line = ",".join(["%.17g"] * n_columns) + "\n"
            # + 0.0 turns -0.0 into 0.0 (and nothing else): the file says 0 where a model gave negative zero
            return ((line * n_rows) % tuple((rows.ravel() + 0.0).tolist())).encode()
        import ctypes

        capacity = self.lib.ehsfmu_rows_capacity(n_rows, n_columns)
        if len(self._buffer) < capacity:
            self._buffer = bytearray(capacity)
        target = (ctypes.c_char * len(self._buffer)).from_buffer(self._buffer)
        length = self.lib.ehsfmu_format_rows(rows.ctypes.data, n_rows, n_columns, self._powers_address,
                                             ctypes.addressof(target))
        del target
        return memoryview(self._buffer)[:length]


class ParquetSink:
    """Streams rows to a Parquet file, one row group per block (needs pyarrow: ``ehsfmu[parquet]``)."""

    def __init__(self, path):
        self.path = Path(path)
        self.rows = 0

    def open(self, columns: list[str]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._columns = list(columns)
        self._schema = pa.schema([(c, pa.float64()) for c in columns])
        self._writer = pq.ParquetWriter(str(self.path), self._schema)

    def consume(self, steps: np.ndarray, rows: np.ndarray) -> None:
        import pyarrow as pa

        if len(rows):
            self._writer.write_table(pa.Table.from_arrays([rows[:, j] for j in range(rows.shape[1])],
                                                          schema=self._schema))
            self.rows += len(rows)

    def close(self) -> None:
        self._writer.close()


def file_sink(path):
    """The sink for ``path`` by its suffix: ``.parquet`` or CSV."""
    path = Path(path)
    if path.suffix == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ValueError(f"{path.name}: Parquet output needs pyarrow (pip install 'ehsfmu[parquet]')") from None
        return ParquetSink(path)
    return CsvSink(path)


class Decimated:
    """Passes on every ``every``-th communication point (``k % every == 0``) to ``sink``."""

    def __init__(self, sink, every: int):
        self.sink, self.every = sink, int(every)

    def open(self, columns):
        self.sink.open(columns)

    def consume(self, steps, rows):
        if self.every == 1:
            self.sink.consume(steps, rows)
        else:
            keep = steps % self.every == 0
            self.sink.consume(steps[keep], rows[keep])

    def close(self):
        self.sink.close()

    def __getattr__(self, name):
        return getattr(self.sink, name)


def write_csv(result: np.ndarray, path) -> None:
    """Write a structured result with header ``time,component.variable,...`` (full float precision)."""
    sink = CsvSink(path)
    sink.open(list(result.dtype.names))
    plain = result.view(np.float64).reshape(len(result), len(result.dtype.names)) if len(result) else \
        np.zeros((0, len(result.dtype.names)))
    sink.consume(np.arange(len(result)), plain)
    sink.close()
