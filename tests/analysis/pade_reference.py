"""Padé approximants of the delay e^{-Δs}: the test suite's independent second method.

The [n/n] Padé approximant of e^{-x} is N(x)/D(x) with
D(x) = Σ_{k=0..n} c_k x^k, N(x) = D(-x), c_k = (2n-k)! n! / ((2n)! k! (n-k)!)
(e.g. Golub and Van Loan, "Matrix Computations", 4th ed., §9.3.1, eq. 9.3.3; the same
coefficients as python-control's ``pade``).
"""

from __future__ import annotations

from math import factorial

import numpy as np
import numpy.typing as npt


def pade_coefficients(n: int) -> npt.NDArray[np.float64]:
    """``c_0..c_n`` of D(x) (ascending powers of x)."""
    return np.array(
        [
            factorial(2 * n - k)
            * factorial(n)
            / (factorial(2 * n) * factorial(k) * factorial(n - k))
            for k in range(n + 1)
        ]
    )


def pade_delay(n: int, delay: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Numerator and denominator of e^{-Δs} in ascending powers of s."""
    c = pade_coefficients(n) * delay ** np.arange(n + 1)
    num = c * (-1.0) ** np.arange(n + 1)
    return num, c


def polyval_asc(coef: npt.NDArray[np.float64], s: npt.ArrayLike) -> npt.NDArray[np.complex128]:
    """Evaluate ascending-power coefficients at s."""
    return np.polynomial.polynomial.polyval(np.asarray(s, dtype=np.complex128), coef)


def pade_loop_roots(
    n: int, delay: float, *, tau: float, kp: float, kv: float, ka: float, h: float, r: int
) -> npt.NDArray[np.complex128]:
    """Roots of D(Δs)(tau s^3 + s^2) + r N(Δs)(ka s^2 + (kv + kp h) s + kp), Padé order n."""
    num, den = pade_delay(n, delay)
    p = np.array([0.0, 0.0, 1.0, tau])
    q = r * np.array([kp, kv + kp * h, ka])
    poly = np.polynomial.polynomial.polyadd(
        np.polynomial.polynomial.polymul(den, p), np.polynomial.polynomial.polymul(num, q)
    )
    roots: npt.NDArray[np.complex128] = np.polynomial.polynomial.polyroots(poly)
    return roots


def pade_margin(n: int, hi: float, **loop: float) -> float:
    """The smallest Δ in (0, hi] where the Padé(n) loop has a root in Re s >= 0 (bisection)."""
    grid = np.linspace(1e-6, hi, 400)
    unstable = [pade_loop_roots(n, d, **loop).real.max() >= 0 for d in grid]  # type: ignore[arg-type]
    if not any(unstable):
        return float("inf")
    k = unstable.index(True)
    lo, up = (0.0 if k == 0 else grid[k - 1]), grid[k]
    for _ in range(50):
        mid = 0.5 * (lo + up)
        if pade_loop_roots(n, mid, **loop).real.max() >= 0:  # type: ignore[arg-type]
            up = mid
        else:
            lo = mid
    return 0.5 * (lo + up)


def pade_platoon_roots(ic: object, n: int, delay: float) -> npt.NDArray[np.complex128]:
    """Roots of det(D(Δs) A(s) + N(Δs) B(s)), the Padé(n) platoon loop, by block companion.

    ``ic`` is a :class:`platoonlab.analysis.interconnection.Interconnection`; its A is
    diagonal with ``tau_i s^3`` leading, so the leading coefficient is ``c_n Δ^n diag(tau)``.
    """
    a = ic.a  # type: ignore[attr-defined]
    b = ic.b  # type: ignore[attr-defined]
    if delay == 0.0:
        n = 0  # e^{0} = 1 exactly; a Padé of order n would have a zero leading coefficient
    num, den = pade_delay(n, delay)
    m = a.shape[0]
    deg = 3 + n
    q = np.zeros((m, m, deg + 1))
    for i in range(m):
        for j in range(m):
            qa = np.polynomial.polynomial.polymul(den, a[i, j])
            qb = np.polynomial.polynomial.polymul(num, b[i, j])
            q[i, j, : qa.size] += qa
            q[i, j, : qb.size] += qb
    lead = q[:, :, deg]
    comp = np.zeros((deg * m, deg * m))
    comp[: (deg - 1) * m, m:] = np.eye((deg - 1) * m)
    inv = np.linalg.inv(lead)
    for k in range(deg):
        comp[(deg - 1) * m :, k * m : (k + 1) * m] = -inv @ q[:, :, k]
    roots: npt.NDArray[np.complex128] = np.linalg.eigvals(comp)
    return roots
