"""The seeded fuzz of tests/test_robustness.py, with its non-converged fraction bounded.

``_fuzz`` (the case generator and its per-increment checks: finite outputs, a slide
that ends early only out of range, every corrupted input a ValueError) lives in
tests/test_robustness.py; here it is run and its counts are asserted, including how
many increments did not converge within the iteration cap.
"""

import pytest

from test_robustness import _fuzz


def _not_converged_fraction(counts, n_increments):
    relaxed = n_increments * (counts["dense"] + counts["fft"])
    return counts["not_converged"] / relaxed


@pytest.mark.filterwarnings("ignore::fftpillar.lattice.AngleWarning")  # radians drawn
def test_fuzz_valid_parameters_give_finite_outputs_and_invalid_ones_valueerror():
    """120 seeded random cases, 2 increments of at most 300 iterations each."""
    counts = _fuzz(120, seed=2024, n_increments=2, max_iter=300, slow=False)
    assert counts["periodic"] > 10 and counts["fft"] > 30 and counts["quartic"] > 30
    assert counts["invalid"] > 15
    # Measured: 13 of 186 increments not converged (0.07); of the 119 converged ones
    # that iterated, the median took 43 iterations and the 99th percentile 80, so the
    # 13 are the hard core (stiff synthetic quartic pairs on soft substrates, issue 7),
    # which 2000 iterations reduce to 17 of 322 (the slow test below).  Bound 0.12:
    # ~9 increments of margin.  A FIRE that never accelerates (power test never
    # true) leaves 132 of 186 unconverged.
    assert _not_converged_fraction(counts, 2) <= 0.12, counts


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::fftpillar.lattice.AngleWarning")
def test_fuzz_converges_with_a_real_iteration_budget():
    """200 cases with 2000 iterations: nearly every increment converges."""
    counts = _fuzz(200, seed=2024, n_increments=2, max_iter=2000, slow=False)
    # Measured: 17 of 322 (0.053) not converged; bound 0.1.
    assert _not_converged_fraction(counts, 2) <= 0.1, counts
    assert counts["out_of_range"] <= 2, counts
