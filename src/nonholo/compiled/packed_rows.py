"""The per-run packed parameter rows of a batch, stored as one shared row and the columns that vary.

A batch of N runs of one case differs from run to run only in a few entries of the packed parameter
vector ``cfg`` (the initial estimates' leakage centre, plant parameters, a seed, some gains); copying the
whole row for every run cost 8·len(cfg) bytes a run (about 2 KB for the paper case, 2 GB for a million
runs in one call).  :class:`PackedRows` keeps the shared row once and an (N, k) table of the k columns
some run changes; the batch engine materialises the full rows one chunk at a time.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PackedRows"]


class PackedRows:
    """N rows equal to ``base`` except in the columns written through ``rows[runs, columns] = values``.

    Indexing follows numpy's for the two-index form (``rows[:, o : o + size]``, ``rows[i, o : o + size]``,
    ``rows[:, j]``), reading and writing; ``rows[a:b]`` (rows only) gives the full (b − a, len(base))
    rows as a new array, and ``np.asarray(rows)`` all of them.

    Parameters
    ----------
    base : ndarray, shape (c,)
        The row every run starts from (the case's packed ``cfg``); copied.
    n_rows : int
        Number of runs N.
    """

    def __init__(self, base: np.ndarray, n_rows: int):
        self.base = np.array(base, dtype=float).ravel()
        self.base.flags.writeable = False
        self.shape = (int(n_rows), self.base.size)
        self._slot = np.full(self.base.size, -1, dtype=np.intp)  # column -> its column of _values, −1 if shared
        self._columns = np.zeros(0, dtype=np.intp)
        self._values = np.empty((self.shape[0], 0))

    @property
    def varied_columns(self) -> np.ndarray:
        """The columns some run may change (in the order they were first written), shape (k,)."""
        return self._columns.copy()

    @property
    def nbytes(self) -> int:
        """Bytes held: the shared row and the varied columns' table."""
        return int(self.base.nbytes + self._values.nbytes + self._slot.nbytes + self._columns.nbytes)

    def __len__(self) -> int:
        return self.shape[0]

    def _split(self, key):
        if not isinstance(key, tuple) or len(key) != 2:
            raise IndexError("PackedRows takes rows[runs, columns] (or rows[a:b] to read whole rows)")
        return key

    def _vary(self, cols: np.ndarray) -> None:
        new = np.unique(cols[self._slot[cols] < 0])
        if new.size:
            self._slot[new] = np.arange(self._columns.size, self._columns.size + new.size)
            self._columns = np.concatenate([self._columns, new])
            self._values = np.hstack([self._values, np.broadcast_to(self.base[new], (self.shape[0], new.size))])

    def __setitem__(self, key, value) -> None:
        runs, columns = self._split(key)
        cols = np.arange(self.shape[1])[columns]
        self._vary(np.atleast_1d(cols))
        self._values[runs, self._slot[cols]] = value

    def __getitem__(self, key) -> np.ndarray:
        if not isinstance(key, tuple):  # whole rows, as the batch kernels read them
            runs = np.arange(self.shape[0])[key]
            out = np.tile(self.base, (np.size(runs), 1))
            out[:, self._columns] = self._values[np.atleast_1d(runs)]
            return out[0] if np.ndim(runs) == 0 else out
        runs, columns = self._split(key)
        cols = np.arange(self.shape[1])[columns]
        flat = np.atleast_1d(cols)
        n = np.size(np.arange(self.shape[0])[runs])
        out = np.tile(self.base[flat], (n, 1))
        varied = self._slot[flat] >= 0
        if varied.any():
            out[:, varied] = np.atleast_2d(self._values[runs][..., self._slot[flat[varied]]]).reshape(n, -1)
        out = out[:, 0] if np.ndim(cols) == 0 else out
        return out[0] if np.ndim(np.arange(self.shape[0])[runs]) == 0 else out

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        full = self[:]
        return full if dtype is None else full.astype(dtype)

    def __repr__(self) -> str:
        return f"PackedRows({self.shape[0]} runs × {self.shape[1]} columns, {self._columns.size} varied)"
