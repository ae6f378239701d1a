"""Vectorised modal synthesis: the exact response of a bank of damped modes to a half-sine force pulse.

Every mode (or any stable complex pole ``lam = -d + i w``) responds to the force F(t) as

    y(t) = Im[ c e^{lam t} G(min(t, T)) ],   G(u) = int_0^u F(tau) e^{-lam tau} d tau   (closed form),

so after the contact (t >= T) the whole signal is ``Im sum_k c_k G_k(T) z_k^n`` with ``z_k = e^{lam_k / sr}``.
That sum is evaluated in blocks of B samples: ``z^(jB + b) = z^(jB) z^b``, i.e. one (J x M) @ (M x B)
matrix product, with only M (B + J) complex exponentials instead of M N sines and exponentials, and no
recurrence (each block's start is an exact power, so no error accumulates). The T seconds of contact
are evaluated directly. Cost ~ 2 M N real multiply-adds in BLAS: ~0.5 ms for 60 modes and 0.5 s.
"""

from __future__ import annotations

import math
from contextlib import AbstractContextManager
from functools import lru_cache

import numpy as np

from caver_cli.sim.excitation import Contact

SAMPLE_RATE = 44_100
BLOCK = 160
"""Samples per block: ~sqrt(N) for N of a few 10^4 balances the exponentials against the product."""


def pulse_integral(lam: np.ndarray, contact: Contact, u: np.ndarray | float) -> np.ndarray:
    """G(u) = int_0^u F0 sin(pi tau / T) e^{-lam tau} d tau for poles ``lam`` (M,) and times ``u``.

    Broadcasts ``lam[:, None]`` against ``u`` when ``u`` is an array (M, len(u)).
    """
    lam = np.asarray(lam, dtype=np.complex128)
    u_arr = np.asarray(u, dtype=np.float64)
    if u_arr.ndim:
        lam = lam[:, None]
    q = math.pi / contact.duration_s
    up, dn = 1j * q - lam, -1j * q - lam
    return contact.peak_force_n / 2j * ((np.exp(up * u_arr) - 1.0) / up - (np.exp(dn * u_arr) - 1.0) / dn)


def render(lam: np.ndarray, weights: np.ndarray, contact: Contact, n_samples: int,
           sr: int = SAMPLE_RATE) -> np.ndarray:
    """``y[n] = Im sum_k weights_k e^{lam_k t} G_k(min(t, T))`` at ``t = n / sr``: float64 (n_samples,)."""
    lam = np.asarray(lam, dtype=np.complex128)
    weights = np.asarray(weights, dtype=np.complex128)
    if lam.size == 0 or n_samples <= 0:
        return np.zeros(max(n_samples, 0))
    step = lam / sr
    coeff = weights * pulse_integral(lam, contact, contact.duration_s)
    blocks = -(-n_samples // BLOCK)
    within = np.exp(np.outer(step, np.arange(BLOCK)))                 # (M, B)
    starts = coeff[:, None] * np.exp(np.outer(step, BLOCK * np.arange(blocks)))  # (M, J)
    with _one_blas_thread():
        y = starts.real.T @ within.imag + starts.imag.T @ within.real  # Im(starts^T within)
    y = y.ravel()[:n_samples]
    during = min(n_samples, math.ceil(contact.duration_s * sr))
    if during:
        # e^{lam t} G(t) = F0/2i [(e^{iqt} - e^{lam t}) / (iq - lam) - (e^{-iqt} - e^{lam t}) / (-iq - lam)]
        t = np.arange(during) / sr
        q = math.pi / contact.duration_s
        a, b = weights / (1j * q - lam), weights / (-1j * q - lam)
        carrier = np.exp(1j * q * t)
        inside = a.sum() * carrier - b.sum() * carrier.conj() - (a - b) @ np.exp(np.outer(lam, t))
        y[:during] = (contact.peak_force_n / 2j * inside).imag
    return y


@lru_cache(maxsize=1)
def _controller():  # noqa: ANN202 - threadpoolctl's type, imported lazily
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _one_blas_thread() -> AbstractContextManager:
    """BLAS on one thread for the small products above: on a busy 2-core machine, OpenBLAS's thread
    hand-off costs 5-10x the product itself."""
    return _controller().limit(limits=1, user_api="blas")
