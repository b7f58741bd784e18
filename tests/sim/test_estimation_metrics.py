"""The convergence window of the estimation metrics (``backend.sim.estimation_metrics``)."""

import numpy as np

from backend.sim.estimation_metrics import mass_convergence_index

TRUE_KG = np.full(10, 10_000.0)
MOVING = np.ones(10, dtype=bool)


def test_not_known_before_the_first_publication_counts_as_outside():
    est = np.array([np.nan, np.nan, 10_100.0, 10_050.0, 10_000.0, 10_000.0, 10_000.0, 10_000.0, 10_000.0, 10_000.0])
    assert mass_convergence_index(est, TRUE_KG, moving=MOVING) == 2


def test_a_stretch_to_be_confirmed_between_publications_is_not_counted():
    est = np.array([np.nan, 12_000.0, 10_000.0, np.nan, np.nan, 10_000.0, 10_100.0, 10_000.0, 10_000.0, 10_000.0])
    assert mass_convergence_index(est, TRUE_KG, moving=MOVING) == 2


def test_a_mass_refuted_while_driving_and_not_known_at_the_end_has_not_converged():
    """A mass refuted and not confirmed again by the end (the road test at the foot of a ramp): what was
    published before is not followed by anything known, so it never converged."""
    est = np.array([np.nan, np.nan, 10_000.0, 10_800.0, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan])
    assert mass_convergence_index(est, TRUE_KG, moving=MOVING) is None
    # without the speed, the trailing stretch is not counted (the convention before moving was passed)
    assert mass_convergence_index(est, TRUE_KG) == 4


def test_a_truck_that_ends_standing_with_its_mass_to_be_confirmed_has_converged():
    """After a long stop the mass is to be confirmed at the next launch; a drive that ends standing has
    not un-learnt it."""
    est = np.array([np.nan, 10_500.0, 10_000.0, 10_000.0, 10_000.0, 10_000.0, np.nan, np.nan, np.nan, np.nan])
    standing_at_end = np.array([True] * 5 + [False] * 5)
    assert mass_convergence_index(est, TRUE_KG, moving=standing_at_end) == 2
