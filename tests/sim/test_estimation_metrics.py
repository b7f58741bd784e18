"""The convergence window of the estimation metrics (``backend.sim.estimation_metrics``)."""

import numpy as np

from backend.sim.estimation_metrics import mass_convergence_index

TRUE_KG = np.full(10, 10_000.0)


def test_not_known_before_the_first_publication_counts_as_outside():
    est = np.array([np.nan, np.nan, 10_100.0, 10_050.0, 10_000.0, 10_000.0, 10_000.0, 10_000.0, 10_000.0, 10_000.0])
    assert mass_convergence_index(est, TRUE_KG) == 2


def test_a_stretch_to_be_confirmed_between_publications_is_not_counted():
    est = np.array([np.nan, 12_000.0, 10_000.0, np.nan, np.nan, 10_000.0, 10_100.0, 10_000.0, 10_000.0, 10_000.0])
    assert mass_convergence_index(est, TRUE_KG) == 2


def test_a_mass_not_known_at_the_end_has_not_converged():
    """A mass refuted and not confirmed again by the end (the road test at the foot of a ramp): the wrong
    published samples before it are not followed by a right one, so it never converged."""
    est = np.array([np.nan, np.nan, 10_800.0, 10_800.0, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan])
    assert mass_convergence_index(est, TRUE_KG) is None
    est_right = est.copy()
    est_right[2:4] = 10_000.0
    assert mass_convergence_index(est_right, TRUE_KG) is None, "unknown at the end: not converged either way"
