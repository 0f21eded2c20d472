"""Closed forms of the square-lattice sums the periodic kernels must reproduce.

The uniform-force constant of a periodic cell on a thick layer: per site,
``u / F = h/(G a^2) + c1/(G a)`` with

    c1 = a (2 - nu) / (8 R) + (2 - nu) / (4 pi) * 4 zeta(1/2) beta(1/2),

the punch self term plus the analytically continued lattice sum of the Cerruti
kernel: ``sum' C(a m) = (2 - nu)/(4 pi G a) sum' 1/|m| I`` (the square lattice
averages ``m_a m_b / |m|^2`` to ``delta_ab / 2``) and the Epstein zeta function of
the square lattice is ``sum' |m|^-2s = 4 zeta(s) beta(s)`` (Riemann zeta times
Dirichlet beta; Hardy and Wright, Zucker).  At s = 1/2 both are evaluated here from
their alternating series with the Cohen-Rodriguez Villegas-Zagier acceleration
(error ~ 5.8^-n, below rounding for n = 40), independently of fftpillar.
"""

import math


def alternating_sum(term, n: int = 40) -> float:
    """``sum_{k >= 0} (-1)^k term(k)`` (CVZ algorithm 1, n terms)."""
    d = (3 + math.sqrt(8)) ** n
    d = (d + 1 / d) / 2
    b, c, s = -1.0, -d, 0.0
    for k in range(n):
        c = b - c
        s += c * term(k)
        b = (k + n) * (k - n) * b / ((k + 0.5) * (k + 1))
    return s / d


#: Riemann zeta(1/2) = eta(1/2) / (1 - 2^(1/2)), eta the alternating zeta.
ZETA_HALF = alternating_sum(lambda k: (k + 1) ** -0.5) / (1 - math.sqrt(2))
#: Dirichlet beta(1/2) = sum (-1)^k / (2k + 1)^(1/2).
BETA_HALF = alternating_sum(lambda k: (2 * k + 1) ** -0.5)


def uniform_force_c1(nu: float, spacing: float, radius: float) -> float:
    """The constant c1 of the module docstring (dimensionless)."""
    return (spacing * (2 - nu) / (8 * radius)
            + (2 - nu) / (4 * math.pi) * 4 * ZETA_HALF * BETA_HALF)
