"""Mel-cepstral distortion (Kubichek 1993) between MCEP sequences, one-to-one, one-to-many, all pairs.

    MCD(x, y) = (10 / ln 10) * mean over frames t of sqrt(2 * sum_d (x[t, d] - y[t, d])^2)     [dB]

Frames are compared one to one (pymcd's ``plain`` mode): every clip is cut at the same place relative to
its peak, so frame t of two clips is the same moment after the impact and no time warping is needed.

Whether c0 counts (``include_c0``; config ``audio.mcd_include_c0``). CAVER's default leaves it out:
c0 is the frame's log energy, and every clip is amplitude-normalised to a unit peak, so what c0 still
carries is the level of the frame relative to the peak -- in the tail of a clip, mostly the background
noise level of the recording and the strike force, not the object. The paper uses MCD as a distance
in timbre (section 3.2), which c1..c13 (the envelope shape) describe. ESPnet and the ``mcd`` package
use the same convention. ``include_c0=True`` gives pymcd's convention (and is what our cross-check
against pymcd uses).

Everything is vectorised over the stored (N, T, D) arrays: no Python loop over samples, only over
fixed-size chunks that keep the working set in cache (one query against 100,000 clips in ~30 ms).
"""

from __future__ import annotations

import math

import numpy as np

MCD_CONST = 10.0 / math.log(10.0) * math.sqrt(2.0)
"""(10 / ln 10) * sqrt(2) = 6.1419 dB per unit cepstral distance."""

_QUERY_CHUNK_BYTES = 512 * 1024  # bank rows processed at once by mcd_to_many: fits in L2 cache
_MATRIX_CHUNK_ELEMENTS = 4_000_000  # (rows x M x T) float64 temporaries of mcd_matrix: ~32 MB


def mcd(a: np.ndarray, b: np.ndarray, *, include_c0: bool = False) -> float:
    """MCD in dB between two (T, D) MCEP sequences of the same shape."""
    a = _sequence(a, "a")
    b = _sequence(b, "b")
    if a.shape != b.shape:
        raise ValueError(f"mcd: shapes differ, {a.shape} vs {b.shape}")
    return float(mcd_to_many(a, b[None], include_c0=include_c0)[0])


def mcd_to_many(query: np.ndarray, bank: np.ndarray, *, include_c0: bool = False) -> np.ndarray:
    """MCD in dB from one (T, D) query to every row of a (N, T, D) bank: float64 (N,).

    Direct differences (exact: the distance of a sequence to itself is 0), computed in float32 chunks.
    """
    query = _sequence(query, "query")
    bank = _bank(bank, "bank", query.shape)
    n, frames, dims = bank.shape
    weights = np.ones(dims, dtype=np.float32)
    if not include_c0:
        weights[0] = 0.0
    out = np.empty(n, dtype=np.float64)
    chunk = max(1, _QUERY_CHUNK_BYTES // (frames * dims * 4))
    buf = np.empty((min(chunk, n), frames, dims), dtype=np.float32)
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        diff = buf[:stop - start]
        np.subtract(bank[start:stop], query, out=diff)
        np.multiply(diff, diff, out=diff)
        per_frame = diff.reshape(-1, dims) @ weights  # squared distance of every frame
        np.sqrt(per_frame, out=per_frame)
        out[start:stop] = per_frame.reshape(stop - start, frames).mean(axis=1, dtype=np.float64)
    return MCD_CONST * out


def mcd_matrix(a: np.ndarray, b: np.ndarray, *, include_c0: bool = False) -> np.ndarray:
    """All-pairs MCD in dB between (N, T, D) and (M, T, D) banks: float64 (N, M).

    Per frame, ||x - y||^2 = ||x||^2 + ||y||^2 - 2 x.y with the cross terms as one batched matrix
    product per frame index. Both banks are first centred on the per-frame mean of ``b`` (distances do
    not change, cancellation in the expansion shrinks) and the expansion is computed in float64 and
    clamped at 0, so values agree with ``mcd`` to ~1e-6 dB.
    """
    a = _bank(a, "a")
    b = _bank(b, "b", a.shape[1:])
    first = 0 if include_c0 else 1
    a64 = np.asarray(a[:, :, first:], dtype=np.float64)
    b64 = np.asarray(b[:, :, first:], dtype=np.float64)
    centre = b64.mean(axis=0)
    a_t = np.ascontiguousarray((a64 - centre).transpose(1, 0, 2))  # (T, N, D')
    b_t = np.ascontiguousarray((b64 - centre).transpose(1, 2, 0))  # (T, D', M)
    norm_a = np.einsum("tnd,tnd->tn", a_t, a_t)
    norm_b = np.einsum("tdm,tdm->tm", b_t, b_t)
    frames, n, m = a_t.shape[0], a_t.shape[1], b_t.shape[2]
    out = np.empty((n, m), dtype=np.float64)
    rows = max(1, _MATRIX_CHUNK_ELEMENTS // max(1, m * frames))
    for start in range(0, n, rows):
        stop = min(n, start + rows)
        sq = np.matmul(a_t[:, start:stop], b_t)  # (T, rows, M) cross terms
        sq *= -2.0
        sq += norm_a[:, start:stop, None]
        sq += norm_b[:, None, :]
        np.maximum(sq, 0.0, out=sq)
        np.sqrt(sq, out=sq)
        out[start:stop] = sq.mean(axis=0)
    return MCD_CONST * out


def _sequence(x: np.ndarray, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float32)
    if x.ndim != 2 or x.shape[0] == 0 or x.shape[1] < 2:
        raise ValueError(f"{name}: expected an MCEP sequence of shape (T, D) with D >= 2, got {x.shape}")
    return x


def _bank(x: np.ndarray, name: str, row_shape: tuple[int, ...] | None = None) -> np.ndarray:
    x = np.asarray(x, dtype=np.float32)
    if x.ndim != 3 or x.shape[1] == 0 or x.shape[2] < 2:
        raise ValueError(f"{name}: expected MCEP sequences of shape (N, T, D) with D >= 2, got {x.shape}")
    if row_shape is not None and x.shape[1:] != tuple(row_shape):
        raise ValueError(f"{name}: rows have shape {x.shape[1:]}, expected {tuple(row_shape)}")
    return x
