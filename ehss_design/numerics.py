"""Numbers that are the same on every machine: canonical roots and round-off cleaning.

Eigenvalues and polynomial roots come out of LAPACK in an order, and with last
digits, that depend on the BLAS kernel (OpenBLAS picks one per processor, or
``OPENBLAS_CORETYPE``). Everything the toolkit reports passes through
:func:`canonical_roots`, so that two machines give the same list in the same order,
and every written complex number through :func:`clean_complex`.

The floors, and why:

* :data:`ROUNDOFF_FLOOR` = 1e-12: a part of a complex number smaller than this
  times its modulus is round-off (the matrices here are at most about 20 x 20
  and scaled, so the round-off of a well-conditioned eigenvalue is about
  1e-15 relative; the floor leaves a factor of 1000), and is written as 0;
* :data:`CLUSTER_RTOL` = 1e-5: roots closer than this, relative to their
  modulus, are one multiple root and are reported as their mean. A root of
  multiplicity k of a defective matrix is computed split by about
  ``eps**(1/k)`` times its conditioning: the paper's double observer poles come
  out 1.6e-7 to 2.4e-7 apart (relative), on one kernel as a real pair, on
  another as a complex pair, while their mean (a symmetric function of the
  roots) is accurate to round-off. Distinct roots that close cannot be told
  apart in double precision anyway.
"""

import numpy as np

__all__ = ["ROUNDOFF_FLOOR", "CLUSTER_RTOL", "canonical_roots", "clean_complex", "stacked_expm", "balancing_scales"]

#: Relative floor below which a real or imaginary part is round-off (see the module docstring).
ROUNDOFF_FLOOR = 1e-12
#: Relative distance below which roots are one multiple root (see the module docstring).
CLUSTER_RTOL = 1e-5


def clean_complex(value: complex, floor: float = ROUNDOFF_FLOOR) -> complex:
    """``value`` with a real or imaginary part below ``floor * |value|`` set to zero.

    Parameters
    ----------
    value : complex
    floor : float
        Relative floor, :data:`ROUNDOFF_FLOOR` by default.

    Returns
    -------
    complex

    Examples
    --------
    >>> clean_complex(complex(-450.0, 2e-14))
    (-450+0j)
    """
    z = complex(value)
    limit = floor * abs(z)
    return complex(0.0 if abs(z.real) <= limit else z.real, 0.0 if abs(z.imag) <= limit else z.imag)


def _clusters(z, rtol):
    """Groups of indices of ``z`` closer than ``rtol`` (relative), single linkage."""
    parent = list(range(len(z)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(z)):
        for j in range(i + 1, len(z)):
            if abs(z[i] - z[j]) <= rtol * max(abs(z[i]), abs(z[j])):
                parent[root(j)] = root(i)
    groups = {}
    for i in range(len(z)):
        groups.setdefault(root(i), []).append(i)
    return list(groups.values())


def canonical_roots(values, rtol: float = CLUSTER_RTOL, floor: float = ROUNDOFF_FLOOR) -> np.ndarray:
    """Roots or eigenvalues in one form and one order on every machine.

    1. Roots within ``rtol`` of each other (relative to their modulus) are one
       multiple root and each is replaced by the group's mean;
    2. parts below ``floor`` times the largest modulus are set to zero, and
       conjugate pairs are made exact (a list closed under conjugation stays so);
    3. the roots are sorted by real part, then by imaginary part (the negative
       one of a pair first).

    Parameters
    ----------
    values : array_like of complex
        Eigenvalues, poles or zeros.
    rtol : float
        :data:`CLUSTER_RTOL` by default.
    floor : float
        :data:`ROUNDOFF_FLOOR` by default.

    Returns
    -------
    numpy.ndarray of complex

    Examples
    --------
    >>> canonical_roots([-450.0 + 2e-8j, -3.0, -450.0 - 2e-8j, -1800.0000001, -1799.9999999])
    array([-1800.+0.j, -1800.+0.j,  -450.+0.j,  -450.+0.j,    -3.+0.j])
    """
    z = np.asarray(values, dtype=complex).ravel().copy()
    if z.size == 0:
        return z
    for group in _clusters(z, rtol):
        if len(group) > 1:
            members = sorted(z[group], key=lambda v: (v.real, abs(v.imag), v.imag))
            z[group] = complex(sum(v.real for v in members) / len(members),
                               sum(v.imag for v in members) / len(members))
    limit = floor * float(np.max(np.abs(z)))
    z = np.array([complex(0.0 if abs(v.real) <= limit else v.real, 0.0 if abs(v.imag) <= limit else v.imag)
                  for v in z])
    upper = sorted((v for v in z if v.imag > 0), key=lambda v: (v.real, v.imag))
    lower = sorted((v.conjugate() for v in z if v.imag < 0), key=lambda v: (v.real, v.imag))
    if len(upper) == len(lower):  # a real matrix's spectrum: make each pair exactly conjugate
        pairs = [complex((a.real + b.real) / 2, (a.imag + b.imag) / 2) for a, b in zip(upper, lower)]
        z = np.array([v for v in z if v.imag == 0] + pairs + [p.conjugate() for p in pairs])
    return np.array(sorted(z, key=lambda v: (v.real, v.imag)), dtype=complex)


#: Coefficients of the degree-13 Pade approximant of exp (Higham 2005, Table 2.3's b_0..b_13).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0,
           960960.0, 16380.0, 182.0, 1.0)
#: The largest 1-norm for which the degree-13 approximant is accurate to double precision (Higham 2005).
_THETA13 = 5.371920351148152


def stacked_expm(M) -> np.ndarray:
    """``expm`` of every matrix of the stack ``M`` (``(N, m, m)``, real), at once.

    Scaling and squaring with the degree-13 Pade approximant (N. J. Higham, The
    scaling and squaring method for the matrix exponential revisited, SIAM J.
    Matrix Anal. Appl. 26 (2005) 1179-1193, Algorithm 2.3 at its top degree):
    each matrix is scaled by ``2**-s`` with its own ``s`` so that its 1-norm is at
    most ``theta_13``, and squared ``s`` times. :func:`scipy.linalg.expm` does the
    same one matrix at a time (with lower degrees for small norms), which for the
    thousands of operating points of an envelope costs a Python call each; the two
    agree to about 1e-14 relative.
    """
    M = np.asarray(M, dtype=float)
    if M.ndim != 3 or M.shape[1] != M.shape[2]:
        raise ValueError(f"stacked_expm takes an (N, m, m) stack, not shape {M.shape}")
    norms = np.abs(M).sum(axis=1).max(axis=1)
    with np.errstate(divide="ignore"):
        squarings = np.maximum(0, np.ceil(np.log2(norms / _THETA13))).astype(int)
    squarings[~np.isfinite(norms) | (norms == 0)] = 0
    A = M / (2.0 ** squarings)[:, None, None]
    b = _PADE13
    eye = np.broadcast_to(np.eye(M.shape[1]), M.shape)
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * eye)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    E = np.linalg.solve(V - U, V + U)
    for k in range(int(squarings.max(initial=0))):
        more = squarings > k
        E[more] = E[more] @ E[more]
    return E


def balancing_scales(A) -> np.ndarray:
    """The diagonal ``s`` of :func:`scipy.linalg.matrix_balance` (no permutation): ``diag(1/s) A diag(s)`` has
    rows and columns of comparable size, as a plant's metres and pascals do not."""
    import warnings

    import scipy.linalg

    A = np.asarray(A, dtype=float)
    if A.size == 0:
        return np.ones(A.shape[0])
    with warnings.catch_warnings():   # scipy casts the scalings to int for its permutation too: above 2^63 that
        warnings.filterwarnings("ignore", "invalid value encountered in cast", RuntimeWarning)   # warns, harmlessly
        _, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return scale
