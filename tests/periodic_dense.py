"""The periodic dense reference operator of the tests.

It lives in the package as the private module :mod:`fftpillar._reference` (the
``fftpillar validate`` command uses it on periodic cases); this module keeps the
tests', validation's and benchmarks' import ``from periodic_dense import ...``.
"""

from fftpillar._reference import PeriodicDenseSubstrate, periodic_dense_matrix

__all__ = ["periodic_dense_matrix", "PeriodicDenseSubstrate"]
