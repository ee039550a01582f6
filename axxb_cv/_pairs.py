"""Sums over motion pairs without forming the motions.

Every closed-form solver reduces its motions ``A_ij = inv(G_j) G_i``, ``B_ij = C_j inv(C_i)``
to a few small sums over the pairs ``(i, j)``.  Entries of the motions are *bilinear* in
per-pose features, e.g. ``R_A,ij = R_Gj^T R_Gi`` or ``q_A,ij = conj(q_Gj) q_Gi``, so a sum of
products of them is a contraction of

    S = sum_{(i, j)} w_ij  L[j] (x) R[i]                                  (1)

for per-pose feature matrices ``L (n, dl)`` and ``R (n, dr)`` and pair weights ``w_ij``.
With all pairs ``i < j`` (what ``cv2.calibrateHandEye`` uses) and no weight, (1) is a prefix
sum over poses, ``sum_j L[j] (x) sum_{i<j} R[i]``: O(n) instead of O(n^2).  Weights that are
functions of per-pair inner products (the rotation angle of a relative motion is a function of
``q_Gj . q_Gi``) are evaluated block by block on Gram matrices and contracted with BLAS, so even
50 million pairs stay in bounded memory and a few seconds.  Explicit pair lists (and the
relative motions given to :func:`axxb_cv.solve_axxb`) go through the same code by gathering.

Small pair sets (the 45 pairs of a 10-pose recording, up to :data:`EXPLICIT_MAX_PAIRS`) are
summed *explicitly* instead: each bilinear quantity is evaluated per pair in one batched
product and every sum or moment is one matrix product.  The prefix sums and Gram blocks cost
a few dozen numpy calls per sum whatever the size, which dominated the time of a 10-pose
calibration; per pair the work is O(m K) for m pairs and K entries, bounded in memory.

This module knows nothing about hand-eye calibration; :mod:`axxb_cv._motions` builds the
features.
"""
from __future__ import annotations

import contextlib
import functools
import os
import threading
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

__all__ = ["PairSet", "Bilinear", "DeferredBilinear", "PairBlock", "moments", "pair_sums",
           "explicit_weights",
           "single_threaded_blas", "EXPLICIT_MAX_PAIRS", "ONE_BLAS_THREAD_FROM"]

#: Pair sets of at most this many pairs (32 poses, all pairs) are summed explicitly (module
#: notes).  Measured through ``calibrateHandEye`` on the five closed forms: a whole call takes
#: 0.6-0.8 times the prefix sums' time at 10 poses, 0.7-1.0 at 30 (Daniilidis 1.3), about
#: the same at 40 and 1.3-1.7 times at 50, where gathering the pairs' blocks costs more than
#: the prefix sums' fixed number of calls.
EXPLICIT_MAX_PAIRS = 500

#: From this many poses, the sums over all pairs run with numpy's BLAS on one thread
#: (:func:`single_threaded_blas`).  Their products are skinny (a few dozen columns) and come
#: in blocks: a multi-threaded BLAS spreads each over every core for microseconds of work,
#: which on a loaded machine turns into waits for the other threads (measured at 1,000
#: poses on 2 busy cores: 5-10 times the single-threaded time).  Large recordings get their
#: parallelism from the pair blocks instead (``_THREADS_FROM``).  Below it a call is too
#: short for the switch (about 10 us) to pay.
ONE_BLAS_THREAD_FROM = 100

# Upper bound on the number of pair entries held at once by a dense block (about 32 MB per
# float64 temporary); the weight functions make a handful of such temporaries.
_BLOCK_ENTRIES = 4_000_000
# Rows of per-pose product features processed at once by the unweighted prefix sums.
_PREFIX_ROWS = 512
# Below this many poses the blocks are too small for threads to pay off.
_THREADS_FROM = 3000
_WORKERS = int(os.environ.get("AXXB_WORKERS", max(1, min(4, os.cpu_count() or 1))))


class PairBlock:
    """A block of pairs handed to weight functions.

    Dense blocks cover the poses ``j`` in ``J`` against every ``i < j_end``; their values
    have shape ``(len(J), i_end)`` and pairs with ``i >= j`` are masked by the caller.
    Sparse blocks cover explicit pairs; their values have shape ``(m,)``.
    """

    __slots__ = ("j", "i", "dense", "key", "whole_of")

    def __init__(self, j, i, dense: bool, key, whole_of: "PairSet | None" = None):
        self.j = j
        self.i = i
        self.dense = dense
        self.key = key  # identifies the block within one pass, for weight caches
        #: The explicit PairSet whose every pair, in order, this block holds (else None):
        #: weight functions may then use per-pair values already computed for that set.
        self.whole_of = whole_of

    def gram(self, X: np.ndarray) -> np.ndarray:
        """Inner products ``X[j] . X[i]`` for the pairs of the block."""
        if self.dense:
            return X[self.j] @ X[self.i].T
        return np.einsum("md,md->m", X[self.j], X[self.i])


@dataclass(frozen=True)
class Bilinear:
    """A per-pair vector quantity ``q_ij[k] = sum_ab E[k, a, b] L[j, a] R[i, b]``.

    Attributes
    ----------
    E : ndarray, shape (K, dl, dr)
        Coefficients.
    L, R : ndarray, shapes (n, dl) and (n, dr)
        Per-pose features of the second (``j``) and first (``i``) pose of a pair.
    values_over : PairSet, optional
        An explicit pair set for which ``pair_values`` holds the quantity already.
    pair_values : ndarray, shape (m, K), optional
        ``q_ij`` for the pairs of ``values_over``, in order (what :meth:`PairSet.evaluate`
        gives): a builder that has them (:class:`~axxb_cv._motions.PoseMotions`) saves every
        explicit sum their evaluation.
    """

    E: np.ndarray
    L: np.ndarray
    R: np.ndarray
    values_over: "PairSet | None" = field(default=None, compare=False, repr=False)
    pair_values: "np.ndarray | None" = field(default=None, compare=False, repr=False)

    def _with_values(self, E, L, R, transform) -> "Bilinear":
        """A new quantity whose known per-pair values are ``transform(pair_values)``."""
        if self.values_over is None:
            return Bilinear(E, L, R)
        return Bilinear(E, L, R, self.values_over, transform(self.pair_values))

    def __add__(self, other: "Bilinear") -> "Bilinear":
        # Concatenate the features; the coefficient tensor becomes block diagonal.
        K = self.E.shape[0]
        if other.E.shape[0] != K:
            raise ValueError("Bilinear quantities of different lengths cannot be added")
        dl1, dr1 = self.E.shape[1:]
        dl2, dr2 = other.E.shape[1:]
        E = np.zeros((K, dl1 + dl2, dr1 + dr2))
        E[:, :dl1, :dr1] = self.E
        E[:, dl1:, dr1:] = other.E
        L, R = np.hstack([self.L, other.L]), np.hstack([self.R, other.R])
        if other.values_over is not self.values_over:
            return Bilinear(E, L, R)
        return self._with_values(E, L, R, lambda v: v + other.pair_values)

    def __neg__(self) -> "Bilinear":
        return self._with_values(-self.E, self.L, self.R, np.negative)

    def __sub__(self, other: "Bilinear") -> "Bilinear":
        return self + (-other)

    def map(self, M: np.ndarray) -> "Bilinear":
        """The quantity ``M @ q_ij`` for a fixed matrix ``M (K', K)``."""
        if self.values_over is not None:
            # (its coefficients are built only if something other than its values is used)
            return DeferredBilinear(lambda: (np.einsum("pk,kab->pab", M, self.E), self.L, self.R),
                                    self.values_over, self.pair_values @ M.T)
        return Bilinear(np.einsum("pk,kab->pab", M, self.E), self.L, self.R)

    def sum(self, pairs: "PairSet", weight=None) -> np.ndarray:
        """``sum_{(i,j)} w_ij q_ij``, shape (K,)."""
        if pairs.explicit:
            return pair_sums(pairs, weight, [self])[0]
        S = pairs.outer_sum(self.L, self.R, weight)
        return np.einsum("kab,ab->k", self.E, S)

    def moment(self, other: "Bilinear", pairs: "PairSet", weight=None) -> np.ndarray:
        """``sum_{(i,j)} w_ij q_ij p_ij^T``, shape (K, K') for ``p = other``."""
        return moments(pairs, weight, [(self, other)])[0]

    def product_features(self, other: "Bilinear"):
        """Per-pose features whose outer sum gives the products ``q_ij[k] p_ij[l]``."""
        dl1, dr1 = self.E.shape[1:]
        dl2, dr2 = other.E.shape[1:]
        L = (self.L[:, :, None] * other.L[:, None, :]).reshape(len(self.L), dl1 * dl2)
        R = (self.R[:, :, None] * other.R[:, None, :]).reshape(len(self.R), dr1 * dr2)
        return L, R

    def contract_product(self, other: "Bilinear", S: np.ndarray) -> np.ndarray:
        """Turn the outer sum of :meth:`product_features` into ``sum w q p^T``."""
        K1, dl1, dr1 = self.E.shape
        K2, dl2, dr2 = other.E.shape
        # sum_{a b c d} E1[k, a, c] E2[l, b, d] S[a, b, c, d] as two matrix products (the
        # contraction order einsum's optimiser finds, without its per-call path search).
        S = S.reshape(dl1, dl2, dr1, dr2).transpose(0, 2, 1, 3).reshape(dl1 * dr1, dl2 * dr2)
        return (self.E.reshape(K1, dl1 * dr1) @ S) @ other.E.reshape(K2, dl2 * dr2).T


class DeferredBilinear(Bilinear):
    """A :class:`Bilinear` with known per-pair values; ``E``, ``L``, ``R`` are built on first use.

    Sums over its own explicit pair set read only the values; the coefficients and features
    (a few numpy calls each) are built by ``build() -> (E, L, R)`` when anything else needs
    them: a sum over another pair set, a product of features, a combination.

    Parameters
    ----------
    build : callable
        ``build() -> (E, L, R)``.
    values_over : PairSet
    pair_values : ndarray, shape (m, K)
    """

    def __init__(self, build, values_over: "PairSet", pair_values: np.ndarray):
        object.__setattr__(self, "_build", build)
        object.__setattr__(self, "values_over", values_over)
        object.__setattr__(self, "pair_values", pair_values)

    def _parts(self):
        parts = self.__dict__.get("_built")
        if parts is None:
            parts = self._build()
            object.__setattr__(self, "_built", parts)
        return parts

    E = property(lambda self: self._parts()[0])
    L = property(lambda self: self._parts()[1])
    R = property(lambda self: self._parts()[2])


def pair_sums(pairs: "PairSet", weight, specs) -> list[np.ndarray]:
    """Sums ``sum w q`` (spec ``q``) and moments ``sum w q p^T`` (spec ``(q, p)``) in one pass.

    A spec may end with a weight index ``k`` (``(q, k)`` or ``(q, p, k)``) when the weight
    function returns a tuple.  The weights are evaluated once for all specs.  Over an explicit
    set the results are read-only views (:func:`_explicit_sums`).
    """
    if pairs.explicit:
        return _explicit_sums(pairs, weight, specs)
    terms, contract = [], []
    for spec in specs:
        if isinstance(spec, Bilinear):
            spec = (spec,)
        k = spec[-1] if not isinstance(spec[-1], Bilinear) else None
        parts = [x for x in spec if isinstance(x, Bilinear)]
        if len(parts) == 1:
            L, R = parts[0].L, parts[0].R
            contract.append(lambda S, q=parts[0]: np.einsum("kab,ab->k", q.E, S))
        else:
            L, R = parts[0].product_features(parts[1])
            contract.append(lambda S, q=parts[0], p=parts[1]: q.contract_product(p, S))
        terms.append((k, L, R))
    sums = pairs.outer_sums(weight, terms)
    return [f(S) for f, S in zip(contract, sums)]


def moments(pairs: "PairSet", weight, specs) -> list[np.ndarray]:
    """Several second moments ``sum w q p^T`` sharing one weight evaluation.

    ``specs`` holds ``(q, p)`` or ``(q, p, k)``; with ``k`` the weight function returns a tuple
    and the moment uses its ``k``-th entry.
    """
    if pairs.explicit:
        return _explicit_sums(pairs, weight, specs)
    terms = []
    for spec in specs:
        q, p = spec[0], spec[1]
        L, R = q.product_features(p)
        terms.append((spec[2], L, R) if len(spec) == 3 else (L, R))
    sums = pairs.outer_sums(weight, terms)
    return [spec[0].contract_product(spec[1], S) for spec, S in zip(specs, sums)]


def explicit_weights(pairs: "PairSet", weight) -> tuple[np.ndarray, ...]:
    """A weight function's values ``(m,)`` on every pair of an explicit set, as a tuple.

    The weights are evaluated on one sparse :class:`PairBlock` holding the whole set, with
    the key ``(0, m)`` (the key of the first block of the other paths too); a weight function
    returning one array gives a 1-tuple.
    """
    i, j = pairs.pair_indices()
    W = weight(PairBlock(j, i, dense=False, key=(0, pairs.n_pairs), whole_of=pairs))
    return W if isinstance(W, tuple) else (W,)


def _explicit_sums(pairs: "PairSet", weight, specs) -> list[np.ndarray]:
    """:func:`pair_sums` for an explicit pair set: quantities per pair, then matrix products.

    The distinct quantities of ``specs`` are evaluated once each (or taken from the
    ``pair_values`` they carry) and put side by side, ``V (m, sum K)``; per weight, every sum
    is a slice of ``w V`` summed over the pairs and every moment a block of ``V^T (w V)``.
    At 10-30 poses the cost is the number of numpy calls, not the arithmetic: one product
    per weight instead of one per spec.  The weights are evaluated once for the whole set (one
    sparse :class:`PairBlock` with the key ``(0, m)``, the key of the first block of the
    other paths too).  The results are read-only views of those products.
    """
    weights = None if weight is None else explicit_weights(pairs, weight)
    slots: dict = {}   # id(quantity) -> its columns of V (a spec names a quantity twice)
    columns = []
    width = 0
    parsed = []
    for spec in specs:
        if isinstance(spec, Bilinear):
            spec = (spec,)
        k = None if isinstance(spec[-1], Bilinear) else spec[-1]
        parts = [x for x in spec if isinstance(x, Bilinear)]
        for q in parts:
            if id(q) not in slots:
                v = q.pair_values if q.values_over is pairs else pairs.evaluate(q.E, q.L, q.R)
                slots[id(q)] = slice(width, width + v.shape[1])
                columns.append(v)
                width += v.shape[1]
        parsed.append((0 if k is None else k, [slots[id(q)] for q in parts]))
    V = columns[0] if len(columns) == 1 else np.concatenate(columns, axis=1)
    sums: dict = {}
    products: dict = {}
    for k, cols in parsed:
        if (k in products) if len(cols) == 2 else (k in sums):
            continue
        wV = V if weights is None else weights[k][:, None] * V
        if len(cols) == 1:
            sums[k] = wV.sum(axis=0)
            sums[k].flags.writeable = False
        else:
            products[k] = V.T @ wV
            products[k].flags.writeable = False
    return [sums[k][cols[0]] if len(cols) == 1 else products[k][cols[0], cols[1]]
            for k, cols in parsed]


def _all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Every ``i < j`` of ``n`` poses in cv2's order (``i`` ascending, then ``j``).

    (``np.nonzero`` of the strict upper triangle is several times faster than
    ``np.triu_indices``, which builds two ``n x n`` index grids.)
    """
    i, j = np.nonzero(np.tri(n, n, -1, dtype=bool).T)
    return i.astype(np.intp, copy=False), j.astype(np.intp, copy=False)


@functools.lru_cache(maxsize=32)
def _all_pairs_cached(n: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_all_pairs` of an explicit set (at most :data:`EXPLICIT_MAX_PAIRS`), read-only.

    Every sum over a small recording needs them, and building them costs as much as a sum.
    """
    i, j = _all_pairs(n)
    i.flags.writeable = False
    j.flags.writeable = False
    return i, j


@functools.lru_cache(maxsize=32)
def _stacked_sides_cached(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``i, j`` of an explicit dense set over ``2 n`` stacked poses: the pairs of poses
    ``0..n-1``, then the same pairs of poses ``n..2n-1`` (read-only)."""
    ii, jj = _stack_sides(*_all_pairs_cached(n), n)
    ii.flags.writeable = False
    jj.flags.writeable = False
    return ii, jj


def _stack_sides(i: np.ndarray, j: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.concatenate([i, i + n]), np.concatenate([j, j + n])


@functools.lru_cache(maxsize=32)
def _flat_pairs_cached(n: int) -> np.ndarray:
    """``i n + j`` of an explicit dense set (read-only): its pairs' rows in an ``(n n, ...)``
    array of every pose with every pose, indexed ``[i, j]``."""
    i, j = _all_pairs_cached(n)
    flat = i * n + j
    flat.flags.writeable = False
    return flat


@functools.lru_cache(maxsize=32)
def _stacked_sides_flat_cached(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(i 2n + j, j 2n + j)`` over the stacked sides (:func:`_stacked_sides_cached`), read-only."""
    ii, jj = _stacked_sides_cached(n)
    out = ii * (2 * n) + jj, jj * (2 * n) + jj
    for a in out:
        a.flags.writeable = False
    return out


WeightFn = Callable[[PairBlock], np.ndarray]


class _BlasThreads:
    """numpy's BLAS limited to one thread while any caller is inside; reentrant, thread-safe.

    threadpoolctl's limiter sets a process-wide count: nested or concurrent uses could restore
    each other's settings in the wrong order, so only the outermost entry limits and the last
    exit restores.  The controller (which lists the loaded libraries) is built once.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._depth = 0
        self._limiter = None
        self._blas = None  # None: not looked up yet; False: threadpoolctl unavailable

    def _libraries(self):
        if self._blas is None:
            try:
                from threadpoolctl import ThreadpoolController
                self._blas = ThreadpoolController().select(user_api="blas") or False
            except Exception:  # noqa: BLE001  (no threadpoolctl, or an unknown BLAS: run as is)
                self._blas = False
        return self._blas

    def __enter__(self):
        with self._lock:
            self._depth += 1
            if self._depth == 1:
                blas = self._libraries()
                if blas:
                    self._limiter = blas.limit(limits=1)
        return self

    def __exit__(self, *exc):
        with self._lock:
            self._depth -= 1
            if self._depth == 0 and self._limiter is not None:
                self._limiter.restore_original_limits()
                self._limiter = None
        return False


_BLAS_THREADS = _BlasThreads()


def single_threaded_blas(n_poses: int):
    """A context in which numpy's BLAS runs on one thread, for recordings of ``n_poses`` poses.

    From :data:`ONE_BLAS_THREAD_FROM` poses (see there why); below, a no-op.  The setting is
    process-wide while inside (threadpoolctl), so other threads' BLAS calls run on one thread
    meanwhile too; nested uses are free.

    Parameters
    ----------
    n_poses : int

    Returns
    -------
    context manager
    """
    if n_poses < ONE_BLAS_THREAD_FROM:
        return contextlib.nullcontext()
    return _BLAS_THREADS


class PairSet:
    """A set of ordered pose pairs ``(i, j)``: all ``i < j`` (dense) or an explicit list.

    Parameters
    ----------
    n_poses : int
    pairs : ndarray of int, shape (m, 2), optional
        Explicit ``(i, j)`` rows; ``None`` means every ``i < j`` in cv2's order.
    """

    def __init__(self, n_poses: int, pairs: np.ndarray | None = None):
        self.n_poses = int(n_poses)
        self.dense = pairs is None
        if self.dense:
            self.i = self.j = None
            self.n_pairs = self.n_poses * (self.n_poses - 1) // 2
        else:
            pairs = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
            self.i = np.ascontiguousarray(pairs[:, 0])
            self.j = np.ascontiguousarray(pairs[:, 1])
            self.n_pairs = len(pairs)
        #: Whether the sums over this set are explicit (module notes).
        self.explicit = self.n_pairs <= EXPLICIT_MAX_PAIRS

    # ------------------------------------------------------------------ indices
    def index_pairs(self) -> np.ndarray:
        """The pairs as an ``(m, 2)`` array ``(i, j)`` (materialised for dense sets)."""
        return np.stack(self.pair_indices(), axis=1)

    def pair_indices(self) -> tuple[np.ndarray, np.ndarray]:
        """The first and second poses ``i (m,)`` and ``j (m,)`` of the pairs, in order.

        Read-only for dense sets (they are cached per ``n``).
        """
        if self.dense:
            return _all_pairs_cached(self.n_poses) if self.explicit else _all_pairs(self.n_poses)
        return self.i, self.j

    def stacked_sides_flat_indices(self) -> tuple[np.ndarray, np.ndarray]:
        """``(i 2n + j, j 2n + j)`` of :meth:`stacked_sides_indices`: the rows ``[i, j]`` and
        ``[j, j]`` of a ``(2n 2n, ...)`` array of every stacked pose with every one."""
        if self.dense and self.explicit:
            return _stacked_sides_flat_cached(self.n_poses)
        ii, jj = self.stacked_sides_indices()
        n2 = 2 * self.n_poses
        return ii * n2 + jj, jj * n2 + jj

    def stacked_sides_indices(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`pair_indices` over two stacked sides of ``n`` poses each, shape ``(2 m,)``.

        The pairs of poses ``0..n-1``, then the same pairs shifted by ``n``: what gathers
        both sides' motions from one array of the ``2 n`` poses.  Read-only for dense sets.
        """
        n = self.n_poses
        if self.dense and self.explicit:
            return _stacked_sides_cached(n)
        return _stack_sides(*self.pair_indices(), n)

    def evaluate(self, E: np.ndarray, L: np.ndarray, R: np.ndarray, E_left=None) -> np.ndarray:
        """A bilinear quantity ``(E, L, R)`` (:class:`Bilinear`) per pair, shape ``(m, K)``.

        ``q[m, k] = L[j_m] . (E[k] R[i_m])``.  The left features are multiplied by the
        coefficients per pose first (``E_left``, ``E`` as the ``(dl, K dr)`` matrix
        ``E.transpose(1, 0, 2).reshape(dl, K * dr)``, may be given precomputed).  For all
        pairs of a small recording the products of every pose with every pose are one BLAS
        product ``(n K, dr) x (dr, n)``, of which the pairs ``i < j`` are gathered: stacked
        per-pair products of small matrices cost far more per pair than BLAS does.  Meant for
        explicit sets: it holds the ``m x K`` values.

        Parameters
        ----------
        E : ndarray, shape (K, dl, dr)
        L, R : ndarray, shapes (n, dl) and (n, dr)
        E_left : ndarray, shape (dl, K dr), optional

        Returns
        -------
        ndarray, shape (n_pairs, K)
        """
        K, dl, dr = E.shape
        if E_left is None:
            E_left = E.transpose(1, 0, 2).reshape(dl, K * dr)
        LE = L.dot(E_left)  # (ndarray.dot: less per-call cost than @ for 2-d operands)
        i, j = self.pair_indices()
        if self.dense and self.explicit:
            # rows [i, j] of every pose with every pose, taken by one flat index
            n = self.n_poses
            return R.dot(LE.reshape(n * K, dr).T).reshape(n * n, K).take(
                _flat_pairs_cached(n), axis=0)
        return (LE.reshape(-1, K, dr)[j] @ R[i][:, :, None])[:, :, 0]

    # ------------------------------------------------------------------ sums
    def outer_sum(self, L: np.ndarray, R: np.ndarray, weight: WeightFn | None = None) -> np.ndarray:
        """``sum_{(i,j)} w_ij L[j] (x) R[i]``, shape ``(dl, dr)``.

        ``weight`` is ``None`` (all ones) or a function of a :class:`PairBlock` returning the
        weights of the block's pairs.
        """
        return self.outer_sums(weight, [(L, R)])[0]

    def outer_sums(self, weight, terms: Sequence[tuple]) -> list[np.ndarray]:
        """Several outer sums sharing the weight evaluation.

        ``terms`` holds ``(L, R)`` or ``(k, L, R)`` tuples; with ``k`` the weight function must
        return a tuple of weights and the term uses weight number ``k``.
        """
        terms = [t if len(t) == 3 else (None, *t) for t in terms]
        with single_threaded_blas(self.n_poses):
            if weight is None:
                return [self._unweighted(L, R) for _, L, R in terms]
            if self.dense:
                return self._dense_weighted(weight, terms)
            return self._sparse_weighted(weight, terms)

    def _unweighted(self, L: np.ndarray, R: np.ndarray) -> np.ndarray:
        L = np.asarray(L, dtype=float)
        R = np.asarray(R, dtype=float)
        if not self.dense:
            out = np.zeros((L.shape[1], R.shape[1]))
            step = max(1, _BLOCK_ENTRIES // max(1, L.shape[1] + R.shape[1]))
            for s in range(0, self.n_pairs, step):
                out += L[self.j[s:s + step]].T @ R[self.i[s:s + step]]
            return out
        # sum_j L[j] (x) P[j] with P[j] = sum_{i<j} R[i]: an exclusive running sum, in row
        # chunks so that memory stays bounded for wide product features.
        out = np.zeros((L.shape[1], R.shape[1]))
        carry = np.zeros(R.shape[1])
        rows = max(1, min(_PREFIX_ROWS, _BLOCK_ENTRIES // max(1, R.shape[1])))
        for s in range(0, self.n_poses, rows):
            Rc = R[s:s + rows]
            P = np.cumsum(Rc, axis=0)
            P -= Rc
            P += carry
            carry = P[-1] + Rc[-1]
            out += L[s:s + rows].T @ P
        return out

    def _dense_blocks(self):
        """Row blocks ``[j0, j1)`` of the strict lower triangle, each against ``i < j1``."""
        n = self.n_poses
        # Several blocks even for small n, so that the triangle (not the square) is computed.
        cap = max(64, -(-n // 8))
        j0 = 0
        while j0 < n:
            # rows * (j0 + rows) <= budget: blocks widen as j grows, memory stays flat.
            rows = int((-j0 + np.sqrt(j0 * j0 + 4.0 * _BLOCK_ENTRIES)) / 2)
            rows = max(1, min(rows, cap, n - j0))
            yield j0, j0 + rows
            j0 += rows

    def _dense_weighted(self, weight, terms) -> list[np.ndarray]:
        # Terms sharing a weight share one BLAS product W @ [R_1 R_2 ...].
        groups: dict = {}
        for t, (k, L, R) in enumerate(terms):
            groups.setdefault(k, []).append(t)
        stacked = {k: np.hstack([terms[t][2] for t in ts]) for k, ts in groups.items()}
        widths = {k: np.cumsum([0] + [terms[t][2].shape[1] for t in ts]) for k, ts in groups.items()}

        def run(bounds):
            j0, j1 = bounds
            W = weight(PairBlock(slice(j0, j1), slice(0, j1), dense=True, key=(j0, j1)))
            Ws = (W,) if not isinstance(W, tuple) else W
            # Only i < j counts: zero the upper part of the square tail of the block.
            tri = np.tri(j1 - j0, j1 - j0, -1, dtype=bool)
            out = [None] * len(terms)
            for k, ts in groups.items():
                WR = self._mask(Ws[0 if k is None else k], j0, tri) @ stacked[k][:j1]
                for t, a, b in zip(ts, widths[k][:-1], widths[k][1:]):
                    out[t] = terms[t][1][j0:j1].T @ WR[:, a:b]
            return out

        blocks = list(self._dense_blocks())
        if len(blocks) == 1 or _WORKERS == 1 or self.n_poses < _THREADS_FROM:
            parts = map(run, blocks)
        else:
            # numpy releases the GIL in its ufuncs and BLAS: large blocks run on all cores.
            # (imported here: concurrent.futures brings logging, 5 ms of `import axxb_cv`)
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(max_workers=_WORKERS) as pool:
                parts = list(pool.map(run, blocks))
        outs = [np.zeros((L.shape[1], R.shape[1])) for _, L, R in terms]
        for part in parts:
            for o, p in zip(outs, part):
                o += p
        return outs

    @staticmethod
    def _mask(W: np.ndarray, j0: int, tri: np.ndarray) -> np.ndarray:
        W = np.array(W, dtype=float, copy=True)
        W[:, j0:] *= tri
        return W

    def _sparse_weighted(self, weight, terms) -> list[np.ndarray]:
        outs = [np.zeros((L.shape[1], R.shape[1])) for _, L, R in terms]
        width = max(L.shape[1] + R.shape[1] for _, L, R in terms)
        step = max(1, _BLOCK_ENTRIES // max(1, width))
        for s in range(0, self.n_pairs, step):
            jj = self.j[s:s + step]
            ii = self.i[s:s + step]
            W = weight(PairBlock(jj, ii, dense=False, key=(s, s + step)))
            Ws = (W,) if not isinstance(W, tuple) else W
            for o, (k, L, R) in zip(outs, terms):
                Wk = Ws[0 if k is None else k]
                o += L[jj].T @ (Wk[:, None] * R[ii])
        return outs

    def count(self, weight: WeightFn | None = None) -> float:
        """Number of pairs (or the sum of their weights)."""
        if weight is None:
            return float(self.n_pairs)
        one = np.ones((self.n_poses, 1))
        if self.explicit:
            return float(pair_sums(self, weight, [Bilinear(np.ones((1, 1, 1)), one, one)])[0][0])
        return float(self.outer_sum(one, one, weight)[0, 0])
