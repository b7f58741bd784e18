"""The run summary carries the motor's torque envelope (for the dashboard's efficiency map): the plant's own
limit, sampled so that a straight line between its points follows it."""

from __future__ import annotations

import numpy as np
import pytest

from backend.sim import simulate
from backend.sim.simulation import motor_envelope
from backend.truck.motor import PAPER_MOTOR, RPM_PER_RADPS, MotorParams, max_torque_nm


@pytest.mark.parametrize(
    "motor",
    [
        PAPER_MOTOR,
        MotorParams(peak_torque_nm=800.0, peak_power_w=250_000.0, max_speed_rpm=9_000.0, taper_fraction=0.05),
    ],
)
def test_envelope_follows_the_plant_limit(motor):
    env = motor_envelope(motor)
    s = np.asarray(env["speed_rpm"])
    t = np.asarray(env["torque_nm"])
    assert s[0] == 0.0 and s[-1] == pytest.approx(motor.max_speed_rpm) and np.all(np.diff(s) > 0)
    assert t[0] == pytest.approx(motor.peak_torque_nm) and t[-1] == 0.0
    # the power never exceeds the peak power, and the corner (base speed) is a point of the envelope
    assert np.all(t * s / RPM_PER_RADPS <= motor.peak_power_w * (1 + 1e-4))
    base_rpm = motor.peak_power_w / motor.peak_torque_nm * RPM_PER_RADPS
    assert np.min(np.abs(s - base_rpm)) < 0.1
    # between the points a straight line stays within 1 Nm of the limit the plant applies
    fine = np.linspace(0.0, motor.max_speed_rpm, 4001)
    exact = np.array([max_torque_nm(motor, x / RPM_PER_RADPS) for x in fine])
    assert np.max(np.abs(np.interp(fine, s, t) - exact)) < 1.0


def test_summary_carries_the_envelope_of_the_motor_the_run_used():
    own = MotorParams(peak_torque_nm=700.0, peak_power_w=200_000.0)
    r = simulate("hill-10deg", motor=own, noise=False)
    env = r.summary["motor_envelope"]
    assert env == motor_envelope(own)
    assert max(env["torque_nm"]) == pytest.approx(700.0)
    # and the run stayed inside it
    w = np.abs(r.trace["motor_speed_rpm"])
    q = np.abs(r.trace["motor_torque_nm"])
    assert np.all(q <= np.interp(w, env["speed_rpm"], env["torque_nm"]) + 1.0)
