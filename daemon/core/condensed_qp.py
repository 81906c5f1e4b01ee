"""The condensed MPC QP's values for one tick (eq. 23-25), the part of ``mpc`` that runs as a
kernel (``fwid.config.kernels``): called from Python it is the reference; compiled by Numba
from this same source it skips the interpreter's cost per array operation (about 40 of them,
a fifth of the compiled tick). Both paths do their matrix products in BLAS (numpy's and, in
Numba, SciPy's OpenBLAS) with the same calls, so they agree bit for bit. The index arrays and
buffers it takes are built once by ``ModelPredictiveController``.
"""

from __future__ import annotations

import numpy as np

NX, NU = 5, 4
KN = 1000.0   # the QP works in kN


def condensed_values(a: np.ndarray, b: np.ndarray, xdot: np.ndarray, x0: np.ndarray,
                     u0: np.ndarray, u_prev: np.ndarray, u_driver: np.ndarray,
                     references: np.ndarray, dt: float, doubling: np.ndarray,
                     response_index: np.ndarray, free_index: np.ndarray,
                     output_index: np.ndarray, output_scale: np.ndarray,
                     tri_index: np.ndarray, px_constant: np.ndarray, driver_scale: float,
                     move_scale: float, powers: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(the sensitivities, flat: x_(j+1) = G_j u + F_j, p x NX x (n_u + 1); P's values in the
    CSC order of its upper triangle; q's inputs part) for the linearisation a = A, b = B (in
    N), xdot = f0 at x0, u0; u_prev, u_driver in kN. ``powers`` is the work buffer."""
    p = (powers.shape[0] // (NU + 2) - 1) // 2
    block = NU + 2
    # Euler step x+ = Ad x + Bd u + e, Ad = I + A dT (eq. 23 discretised). Every response is a
    # power of Ad times W_0 = [Bd | e | Ad x0]: W_k = Ad^k W_0, k = 0..p-1, with their running
    # sums C_k = W_0 + .. + W_k; ``powers`` holds them transposed (block k: rows 6k..6k+5; the
    # sums from block p; block 2p stays zero), so a doubling step is one product of rows.
    ad = dt * a + np.eye(NX)
    w = powers
    w[0:NU] = np.ascontiguousarray(((dt * KN) * b).T)
    w[NU:NU + 1] = (dt * (xdot - a @ x0 - b @ u0)).reshape(1, NX)
    w[NU + 1:block] = (ad @ x0).reshape(1, NX)
    w[p * block:(p + 1) * block] = w[0:block].copy()
    power = ad
    for k in range(doubling.shape[0]):
        # W_(m+i) = Ad^m W_i and C_(m+i) = C_(m-1) + Ad^m C_i, i < count, m = 1, 2, 4, ..
        if k:
            power = power @ power
        m, count = doubling[k, 0], doubling[k, 1]
        power_t = np.ascontiguousarray(power.T)
        w[m * block:(m + count) * block] = w[0:count * block] @ power_t
        sums = (w[p * block:(p + count) * block] @ power_t).reshape(count, block, NX)
        sums += w[(p + m - 1) * block:(p + m) * block].reshape(1, block, NX)
        w[(p + m) * block:(p + m + count) * block] = sums.reshape(count * block, NX)
    # Gathered into the sensitivities: u_c's columns from W_(j-c) (the held last input from
    # C_(j-n_c+1)), the free response from C_j of e plus W_j's Ad^(j+1) x0.
    flat = w.ravel()
    sensitivity = flat[response_index] + flat[free_index]
    # Tracking (eq. 24-25): outputs y = S u + f (vx and r of every step), each scaled by
    # sqrt(2 w): P's tracking part is S'S, q's S'(f - y_ref).
    n_u = sensitivity.shape[0] // (p * NX) - 1
    outputs = sensitivity[output_index].reshape(2 * p, n_u + 1) * output_scale
    s = np.ascontiguousarray(outputs[:, :n_u])
    residual = outputs[:, n_u] - output_scale[:, 0] * references
    # (s' as its own array: numpy would take s.T @ s to BLAS's syrk, Numba to its gemm, and the
    # two sum in different orders; both paths call gemm and agree bit for bit)
    n_tri = tri_index.shape[0]
    tracking = (np.ascontiguousarray(s.T) @ s).ravel()[tri_index]
    px = np.concatenate((px_constant[:n_tri] + tracking, px_constant[n_tri:]))
    driver = (np.ones((n_u // NU, 1)) * (driver_scale * u_driver).reshape(1, NU)).ravel()
    move = np.concatenate((move_scale * u_prev, np.zeros(n_u - NU)))
    return sensitivity, px, s.T @ residual + driver - move
