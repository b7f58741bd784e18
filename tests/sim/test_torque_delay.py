"""A network delay of the torque signal off the 10 ms step grid (issue 10, item 6): the plant reads the
motor's torque between two steps, the TCU aligns it the same way, and a delay on the grid is as before."""

import numpy as np
import pytest

from backend.sim import simulate
from backend.tcu.calibration import default_calibration
from backend.tcu.estimator_replay import estimate_log
from backend.tcu.measurement import measurements_from_trace
from backend.truck.sensors import DEFAULT_SENSORS


def _noiseless(delay_s, scn="stop-and-go"):
    return simulate(scn, seed=0, noise=False, sensors=DEFAULT_SENSORS._replace(torque_delay_s=delay_s)).trace


@pytest.mark.parametrize(("delay_s", "n", "f"), [(0.02, 2, 0.0), (0.025, 2, 0.5), (0.037, 3, 0.7)])
def test_the_torque_read_is_the_motor_torque_of_delay_ago(delay_s, n, f):
    """The TCU reads at step k the motor's torque of (k − n − f)·dt: between the torques the motor gave
    at steps k − n and k − n − 1 (the network samples the motor at its own instants). Before, a delay
    was rounded to the step grid (25 ms read as 20 ms: numpy rounds 2.5 to 2)."""
    tr = _noiseless(delay_s)
    tm = tr["motor_torque_nm"]
    read = tr["torque_meas_nm"][n + 1 :]
    expected = (1.0 - f) * tm[1:-n] + f * tm[: -n - 1]
    assert np.max(np.abs(tm)) > 300.0
    np.testing.assert_allclose(read, expected, rtol=0, atol=1e-9)
    if f > 0.0:
        # not the torque of a whole step: the nearest step's torque differs by up to a step's change
        assert np.max(np.abs(read - tm[1:-n])) > 20.0


def _nis_by_calibrated_delay(tr, delays_s):
    cal0 = default_calibration().estimator
    log = measurements_from_trace(tr)
    out = []
    for d in delays_s:
        e = estimate_log(log, cal=cal0._replace(torque_delay_s=float(d), noise_adapt_s=0.0, torque_delay_std_s=0.0))
        mv = e["moving"] > 0
        out.append(float(np.nansum(e["speed_innovation_nis"][mv])))
    return np.array(out)


@pytest.mark.parametrize("true_s", [0.025, 0.033])
def test_the_estimator_aligns_a_delay_between_two_steps(true_s):
    """Without noise the filter's normalised innovations are smallest at the true delay on a 1 ms
    grid: the TCU interpolates the torque it received between its last two samples. Aligned on whole
    steps (the old rounding) both neighbours on the 10 ms grid are worse."""
    tr = _noiseless(true_s)
    delays = np.round(np.arange(true_s - 0.008, true_s + 0.0081, 0.001), 4)
    nis = _nis_by_calibrated_delay(tr, delays)
    assert abs(delays[int(np.argmin(nis))] - true_s) <= 0.0010001, dict(zip(delays, nis.round(1), strict=True))
    lo, hi = np.floor(true_s * 100) / 100, np.ceil(true_s * 100) / 100
    on_grid = _nis_by_calibrated_delay(tr, (lo, hi))
    assert nis.min() < 0.8 * on_grid.min(), (nis.min(), on_grid)


def test_a_delay_on_the_step_grid_is_unchanged_by_the_interpolation():
    """20 ms reads the torque of exactly two steps ago, and 20.0000000001 ms (a float from a unit
    conversion) the same: no interpolation weight on the older sample."""
    a = _noiseless(0.02)
    b = _noiseless(0.02 + 1e-12)
    for col in ("torque_meas_nm", "mass_est_kg", "gear", "speed_kmh"):
        np.testing.assert_array_equal(a[col], b[col])


@pytest.mark.parametrize("bad", [-0.01, float("nan"), 2.0])
def test_a_delay_outside_0_to_1_s_is_refused(bad):
    with pytest.raises(ValueError, match="sensors.torque_delay_s"):
        simulate("stop-and-go", sensors=DEFAULT_SENSORS._replace(torque_delay_s=bad))


def _nll_argmin_s(tr, delays_s):
    """The calibrated delay with the smallest −2 ln L (Σ ν²/S + ln S over the moving samples) of the
    filter with its discrete tests off (``delay_ident.likelihood_runs``): a smooth function of the delay."""
    from backend.tcu.delay_ident import likelihood_runs, neg2_log_likelihood

    dc = default_calibration()
    runs, use = likelihood_runs(measurements_from_trace(tr), dc.estimator, dc.vehicle, delays_s, skip_launches=False)
    return float(delays_s[int(np.argmin(neg2_log_likelihood(runs, use)))])


@pytest.mark.parametrize("seed", [0, 1])
def test_with_noise_a_driver_launch_tells_the_delay_without_bias(seed):
    """Sensor noise on, ``stop-and-go``, a true delay of 25 ms (between two steps): the likelihood's
    minimum is within 1 ms of it with the default driver, who sees the speed through a 0.3 s lag. The
    driver who answered the raw measured speed put the speed sensor's noise into the torque it asked
    (closed-loop identification), and the minimum fell on 20 ms in every seed."""
    from backend.sim.driver import DEFAULT_DRIVER

    sens = DEFAULT_SENSORS._replace(torque_delay_s=0.025)
    delays = np.round(np.arange(0.017, 0.0331, 0.001), 4)
    human = simulate("stop-and-go", seed=seed, sensors=sens).trace
    robot = simulate("stop-and-go", seed=seed, sensors=sens, driver=DEFAULT_DRIVER._replace(speed_lag_s=0.0)).trace
    assert abs(_nll_argmin_s(human, delays) - 0.025) <= 0.0010001
    assert _nll_argmin_s(robot, delays) <= 0.0210001
