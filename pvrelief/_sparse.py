"""Sparse products on every core: a CSR matrix cut into row blocks, multiplied in threads.

SciPy's sparse products run on one core but release the GIL, so the blocks of
one product run side by side. The decomposition's solves are chains of such
products (hundreds on a scan), which is where a second core pays.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

# Below this many stored entries a product takes well under a millisecond: threads would cost more than they save.
_MIN_SPLIT = 1 << 17
_pool = None


def _forget_pool() -> None:
    global _pool
    _pool = None


# A forked child has none of the parent's threads: it makes its own pool, or its products would wait forever.
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def workers() -> int:
    """The cores this process may use (at most 4: the products are memory-bound beyond)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        cores = os.cpu_count() or 1
    return max(1, min(4, cores))


def pool() -> ThreadPoolExecutor:
    """The shared pool (made on first use) of :func:`workers` threads, and at least 3.

    Three: the three coordinates' solves of :func:`pvrelief.decompose` then run
    side by side even on two cores, rather than two and then one alone.
    """
    global _pool
    if _pool is None:
        _pool = ThreadPoolExecutor(max(3, workers()), thread_name_prefix="pvrelief-sparse")
    return _pool


class RowSplit:
    """A CSR matrix whose products ``split @ x`` are computed in row blocks on :func:`workers` threads.

    The result equals ``matrix @ x`` exactly: each row is summed as SciPy sums it.
    """

    def __init__(self, matrix):
        matrix = matrix.tocsr()
        self.shape, self.dtype = matrix.shape, matrix.dtype
        self._blocks = [(a, b, _rows(matrix, a, b)) for a, b in _row_blocks(matrix)]

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        return self.product(x)

    def product(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``matrix @ x``, into ``out`` when given (of the product's shape and dtype: no fresh memory)."""
        if out is None:
            out = np.empty((self.shape[0], *x.shape[1:]), dtype=np.result_type(self.dtype, x.dtype))

        def product(block):
            first, stop, rows = block
            out[first:stop] = rows @ x

        if len(self._blocks) == 1:
            product(self._blocks[0])
        else:
            for done in [pool().submit(product, block) for block in self._blocks]:
                done.result()
        return out


def _row_blocks(matrix) -> list:
    """``(first, stop)`` row ranges of a CSR matrix, one per worker (one when small), of about equal stored entries."""
    parts = workers() if matrix.nnz >= _MIN_SPLIT else 1
    # entries, not rows: each thread then has the same work
    cuts = np.searchsorted(matrix.indptr, np.linspace(0, matrix.nnz, parts + 1)[1:-1])
    bounds = [0, *cuts.tolist(), matrix.shape[0]]
    return [(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def _rows(matrix, first: int, stop: int):
    """Rows ``first:stop`` of a CSR matrix, sharing its values and column indices (no copy of them)."""
    import scipy.sparse as sp

    lo, hi = matrix.indptr[first], matrix.indptr[stop]
    rows = sp.csr_matrix((stop - first, matrix.shape[1]), dtype=matrix.dtype)
    # set directly: SciPy's constructor would copy views of less than half their array ("pruning" them)
    rows.indptr = matrix.indptr[first:stop + 1] - lo
    rows.indices, rows.data = matrix.indices[lo:hi], matrix.data[lo:hi]
    rows.has_sorted_indices = matrix.has_sorted_indices
    return rows


def galerkin(basis, matrix):
    """``P^T A P`` for a CSR ``basis`` ``P`` and a CSR or diagonal (1D) ``matrix`` ``A``, in row blocks on the threads.

    It is the sum over row blocks ``k`` of ``P_k^T (A_k P)``: each block's
    product is independent, and the sum of coarse matrices is cheap. The
    blocks are of at most :data:`GALERKIN_ROWS` rows, so that the products
    ``A_k P`` held at once stay small whatever the number of rows.
    """
    import scipy.sparse as sp

    basis = basis.tocsr()

    def term(first, stop):
        rows = _rows(basis, first, stop)
        if isinstance(matrix, np.ndarray):  # diagonal: A_k P = A_k P_k, the block's rows scaled
            scaled = sp.csr_matrix((rows.data * np.repeat(matrix[first:stop], np.diff(rows.indptr)), rows.indices,
                                    rows.indptr), rows.shape)
        else:
            scaled = _rows(matrix, first, stop) @ basis
        return rows.T.tocsr() @ scaled

    blocks = [(first, min(first + GALERKIN_ROWS, stop)) for first0, stop in _row_blocks(basis)
              for first in range(first0, stop, GALERKIN_ROWS)]
    terms = list(pool().map(lambda bound: term(*bound), blocks))
    total = terms[0]
    for other in terms[1:]:
        total = total + other
    return total.tocsr()


#: Rows per block of :func:`galerkin`.
GALERKIN_ROWS = 1 << 17


class SymmetricSplit:
    """A symmetric matrix ``A = U + U^T + diag(d)`` held as its strict upper triangle ``U`` (CSR) and diagonal.

    Half the memory of the whole matrix; its products ``A @ x`` are ``U x``
    (:class:`RowSplit`, on every core), ``U^T x`` (the transpose's CSC view)
    and ``d x``. :meth:`galerkin` and :meth:`squared_product` are those of
    ``A``.
    """

    def __init__(self, upper, diagonal: np.ndarray):
        self.upper = upper.tocsr()
        self.diagonal = np.asarray(diagonal, dtype=np.float64)
        self.shape = self.upper.shape
        self._split = RowSplit(self.upper)

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        return self.product(x)

    def product(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``A @ x`` (``(n,)`` or ``(n, k)``), into ``out`` when given."""
        out = self._split.product(x, out=out)
        out += self.upper.T @ x
        out += (self.diagonal if x.ndim == 1 else self.diagonal[:, None]) * x
        return out

    def galerkin(self, basis):
        """``P^T A P`` (:func:`galerkin`): ``G + G^T`` plus the diagonal's, ``G = P^T U P``."""
        part = galerkin(basis, self.upper)
        return (part + part.T + galerkin(basis, self.diagonal)).tocsr()

    def squared_product(self, vector: np.ndarray) -> np.ndarray:
        """``(A o A) v``: the entries of ``A`` squared, times ``v``."""
        upper = self.upper
        rows = self.shape[0]
        out = np.square(self.diagonal) * vector
        for first in range(0, rows, _SQUARED_ROWS):  # U's rows and U's columns (U^T's rows), a block at a time
            stop = min(first + _SQUARED_ROWS, rows)
            lo, hi = upper.indptr[first], upper.indptr[stop]
            values = np.square(upper.data[lo:hi])
            row = np.repeat(np.arange(first, stop), np.diff(upper.indptr[first:stop + 1]))
            out[first:stop] += np.bincount(row - first, values * vector[upper.indices[lo:hi]], minlength=stop - first)
            out += np.bincount(upper.indices[lo:hi], values * vector[row], minlength=rows)
        return out

    def full(self):
        """``A`` as one CSR matrix (canonical: sorted columns, no explicit zeros)."""
        import scipy.sparse as sp

        matrix = (self.upper + self.upper.T + sp.diags(self.diagonal)).tocsr()
        matrix.eliminate_zeros()
        return matrix

    def restricted(self, index: np.ndarray):
        """The matrix on the rows and columns ``index`` (increasing) alone."""
        return SymmetricSplit(self.upper[index][:, index], self.diagonal[index])


# Rows per block of SymmetricSplit.squared_product.
_SQUARED_ROWS = 1 << 20
