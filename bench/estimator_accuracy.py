"""Accuracy of the mass and gradient estimators per class of launch and drive (issues 3 and 10).

For every class × mass × seed it prints: the time from moving to a lasting ±2 % mass (``t2%``), when
the mass is first published (``pub_s``), the final mass error, the largest published mass error,
the published gradient's largest and RMS error (what the trace shows: NaN, "not yet known", is not
counted), the largest published gradient error before the mass had converged to ±2 % (``pre``), the
share of the moving time with a published gradient, and for load changes the re-learning time and the
largest published mass error from the relaunch on (``m_aft%``). Launch diagnostics: the error at the
first publication (``m@pub%``), when the worst published gradient was (``g_at_s``), who published the mass
first (``src``: ``LF`` a launch-fit hand-over, ``KF`` the filter), the hand-over's time after moving, error
and considered 1σ (``lf_s``, ``lf_err%``, ``lf_sd%``), how far the truck rolled back (``roll_m``), the largest
published mass error in units of the 1σ the trace states (``z_max``; in the summary also over the
run's last 10 s), how often a test refuted a
published mass (a shift's or a launch's, ``MEST_ShiftCheckZ``, or the road test, ``MEST_RoadCheckLlr``), and for a
launch the fit did not hand over its first window's last fit (``lf_refused``: σ, residual RMS in noise
units, samples, mass error). The launch classes (``--only "launch class"``) are issue 10's item 7 (see
docs/LAUNCH_CLASSES.md); ``OverDistance`` gives a class its gradient over distance (a road).
Then a summary per class (with the failures: published mass > 3 %, gradient > 0.015, NaN), whole
delivery and collection rounds with a load change at every stop (``bench/real_drives.py``; select with
``--only "real drives"``), and the simulator's warm run time against a bare kernel reference.

    python bench/estimator_accuracy.py [--seeds N] [--quick] [--only TEXT] [--set NAME=VALUE ...] [--smoke]

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): seed 0, the paper's estimator cases only
(``bench/real_drives.py`` has its own smoke run), 3 timed runs per strategy.

``--set`` runs every case with calibration parameters changed from ``paper-default`` (scalars), e.g.
``--set GEST_LoadJerk=0.003``: what a calibration change does to every class.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from backend.sim import simulate
from backend.sim.scenarios import Scenario
from backend.tcu.calibration import default_calibration
from backend.tcu.estimator_replay import estimate_log
from backend.tcu.measurement import measurements_from_trace
from backend.truck.sensors import DEFAULT_SENSORS
from backend.truck.vehicle import PAPER_VEHICLE

try:  # run as a script (bench/ first on the path) or imported as bench.estimator_accuracy
    import real_drives
except ImportError:
    from bench import real_drives

MISMATCH_VEHICLE = PAPER_VEHICLE._replace(
    roll_coeff=PAPER_VEHICLE.roll_coeff * 1.2, driveline_eff=PAPER_VEHICLE.driveline_eff - 0.02
)
SIN3 = float(np.sin(np.radians(-3.0)))


def _gentle(m):
    return Scenario.custom(
        duration_s=30.0,
        mass_kg=m,
        grade_t_s=(0.0,),
        grade_sin=(0.0,),
        pedal_t_s=(0.0, 5.0, 12.0),
        pedal_pct=(0.0, 20.0, 80.0),
        id="gentle-flat",
    )


def _braking(m):
    return Scenario.custom(
        duration_s=50.0,
        mass_kg=m,
        grade_t_s=(0, 12, 16),
        grade_sin=(0, 0, SIN3),
        pedal_t_s=(0, 1, 12, 13),
        pedal_pct=(0, 60, 60, 0),
        brake_t_s=(0, 20, 20.3, 22, 22.3, 30, 30.3, 31, 31.3, 40, 40.3, 43, 43.3),
        brake_pct=(0, 0, 12, 12, 0, 0, 20, 20, 0, 0, 8, 8, 0),
        id="brake-dabs-3deg",
    )


def _pedal_change(m):
    """Cruise, then tip-in / back-out of the pedal on the flat (changes of force while driving)."""
    return Scenario.custom(
        duration_s=60.0,
        mass_kg=m,
        grade_t_s=(0.0,),
        grade_sin=(0.0,),
        pedal_t_s=(0, 3, 20, 20.5, 30, 30.5, 40, 40.5),
        pedal_pct=(0, 25, 25, 70, 70, 20, 20, 60),
        id="pedal-changes",
    )


def _load_change(m0, m1, grade_t_s=(0.0,), grade_sin=(0.0,), tag=""):
    """Braked stop at 27 s, the load changes at 37 s (the TCU is not told), relaunch at 47 s."""

    def make(_m):
        return Scenario.custom(
            duration_s=75.0,
            mass_kg=m0,
            grade_t_s=grade_t_s,
            grade_sin=grade_sin,
            target_t_s=(0.0, 2.0, 14.0, 20.0, 27.0, 47.0, 61.0, 75.0),
            target_speed_kmh=(0.0, 0.0, 30.0, 30.0, 0.0, 0.0, 40.0, 40.0),
            load_changes=((37.0, m1),),
            id=f"lc{tag}-{m0 / 1000:.0f}-{m1 / 1000:.0f}",
        )

    return make


def _short_stop_load_change(m0, m1, stop_s=2.0):
    """A 2 s stop at 27 s in which the load changes (no real load changes that fast; the filter assumes
    none in a stop shorter than MEST_Relearn_s, the launch and shift tests do not)."""

    def make(_m):
        return Scenario.custom(
            duration_s=75.0,
            mass_kg=m0,
            grade_t_s=(0.0,),
            grade_sin=(0.0,),
            target_t_s=(0.0, 2.0, 14.0, 20.0, 27.0, 27.0 + stop_s, 41.0 + stop_s, 75.0),
            target_speed_kmh=(0.0, 0.0, 30.0, 30.0, 0.0, 0.0, 40.0, 40.0),
            load_changes=((27.0 + stop_s / 2, m1),),
            id=f"short-stop-{m0 / 1000:.0f}-{m1 / 1000:.0f}",
        )

    return make


def _driver_launch(grade_t_s, grade_sin, tag):
    """Speed-following driver: held on the brake until 2 s, then 0→30 km/h by 14 s. At the start the
    driver takes the foot off the brake before pressing the accelerator: on a grade the truck may roll
    (back uphill, forward downhill) before the pedal."""

    def make(m):
        return Scenario.custom(
            duration_s=30.0,
            mass_kg=m,
            grade_t_s=grade_t_s,
            grade_sin=grade_sin,
            target_t_s=(0.0, 2.0, 14.0),
            target_speed_kmh=(0.0, 0.0, 30.0),
            id=f"drv{tag}",
        )

    return make


def _pedal_launch(pedal_t_s, pedal_pct, brake_t_s=(0.0,), brake_pct=(0.0,), grade_t_s=(0.0,), grade_sin=(0.0,), tag=""):
    """Pedal and brake profiles (%, over time) on a gradient over time, 30 s."""

    def make(m):
        return Scenario.custom(
            duration_s=30.0,
            mass_kg=m,
            grade_t_s=grade_t_s,
            grade_sin=grade_sin,
            pedal_t_s=pedal_t_s,
            pedal_pct=pedal_pct,
            brake_t_s=brake_t_s,
            brake_pct=brake_pct,
            id=tag,
        )

    return make


class OverDistance:
    """A scenario whose gradient is given over the distance travelled (``x_m``, ``grade_sin``): the
    plant reads it at the truck's position (``Scenario.grade_over_distance``)."""

    def __init__(self, make, x_m, grade_sin, tag):
        self.make, self.x_m, self.grade_sin, self.tag = make, np.asarray(x_m), np.asarray(grade_sin), tag

    def build(self, m):
        scn = self.make(m, (0.0,), (0.0,), self.tag)
        return scn.with_grade_over_distance(tuple(self.x_m.tolist()), tuple(self.grade_sin.tolist()))


def _drv_launch_grade(m, grade_t_s, grade_sin, tag):
    return _driver_launch(grade_t_s, grade_sin, tag)(m)


def _gentle_launch_grade(m, grade_t_s, grade_sin, tag):
    return _pedal_launch(
        (0.0, 1.0, 6.0, 13.0), (0.0, 0.0, 20.0, 80.0), grade_t_s=grade_t_s, grade_sin=grade_sin, tag=tag
    )(m)


SIN6 = 0.06
DELAY_30 = DEFAULT_SENSORS._replace(torque_delay_s=0.03)
DELAY_50 = DEFAULT_SENSORS._replace(torque_delay_s=0.05)
DELAY_25 = DEFAULT_SENSORS._replace(torque_delay_s=0.025)  # off the 10 ms step grid: read between two steps
DELAY_35 = DEFAULT_SENSORS._replace(torque_delay_s=0.035)
LAUNCH_MASSES = (6800.0, 10000.0, 14400.0, 18000.0, 22000.0)

CLASSES = {
    "paper estimator cases (Figs. 6-8)": [
        ("estimator-hill", 6800.0, {}),
        ("estimator-hill", 14400.0, {}),
        ("estimator-flat", 22000.0, {}),
    ],
    "hill-10deg, gentle pedal (Fig. 14)": [
        ("hill-10deg", m, {"strategy": "adaptive"}) for m in (6800.0, 14400.0, 22000.0)
    ],
    "gentle pedal launch, flat": [(_gentle, m, {}) for m in (8000.0, 12500.0, 19000.0)],
    "pedal changes while cruising": [(_pedal_change, m, {}) for m in (8000.0, 14400.0, 22000.0)],
    "driver launch: stop-and-go": [("stop-and-go", m, {}) for m in (6800.0, 14400.0, 22000.0)],
    "driver launch: hill held at 40 km/h": [("hill-40kmh", m, {}) for m in (6800.0, 14400.0, 22000.0)],
    "braking on -3 deg with brake dabs": [(_braking, m, {}) for m in (8000.0, 14400.0, 22000.0)],
    "load change at a stop (delivery 22->8 t, pick-up 8->22 t)": [
        ("delivery-stop", None, {}),
        ("pickup-stop", None, {}),
    ],
    "load change at a stop on a 5 % grade and after braking onto a 3 % ramp": [
        (_load_change(22000.0, 8000.0, (0.0,), (0.05,), "-g5"), 8000.0, {}),
        (_load_change(8000.0, 22000.0, (0.0,), (0.05,), "-g5"), 22000.0, {}),
        (_load_change(22000.0, 8000.0, (0.0, 21.0, 26.0), (0.0, 0.0, 0.03), "-ramp"), 8000.0, {}),
        (_load_change(8000.0, 22000.0, (0.0, 21.0, 26.0), (0.0, 0.0, 0.03), "-ramp"), 22000.0, {}),
    ],
    "load change in a stop shorter than MEST_Relearn_s (2 s; the filter assumes none)": [
        (_short_stop_load_change(22000.0, 8000.0), 8000.0, {}),
        (_short_stop_load_change(8000.0, 22000.0), 22000.0, {}),
    ],
    "torque delay 30 ms (calibrated 20 ms), paper cases": [
        (s, m, {"sensors": DEFAULT_SENSORS._replace(torque_delay_s=0.03)})
        for s, m in (("estimator-hill", 6800.0), ("estimator-hill", 14400.0), ("estimator-flat", 22000.0))
    ],
    "noise x2, paper cases": [
        (s, m, {"sensors": DEFAULT_SENSORS.scaled(2.0)})
        for s, m in (("estimator-hill", 6800.0), ("estimator-hill", 14400.0), ("estimator-flat", 22000.0))
    ],
    "model mismatch (f x1.2, eta -0.02), paper cases": [
        (s, m, {"vehicle": MISMATCH_VEHICLE})
        for s, m in (("estimator-hill", 6800.0), ("estimator-hill", 14400.0), ("estimator-flat", 22000.0))
    ],
    # ---- issue 10, item 7: classes the launch fit was not tuned on (select with --only "launch class") ----
    "launch class: control: driver launch on the flat (0->30 km/h from 2 s)": [
        (_driver_launch((0.0,), (0.0,), "-flat"), m, {}) for m in LAUNCH_MASSES
    ],
    "launch class: driver launch on a 5 % uphill (brake off before the pedal: rolls back)": [
        (_driver_launch((0.0,), (0.05,), "-up5"), m, {}) for m in LAUNCH_MASSES
    ],
    "launch class: driver launch on a 5 % downhill (brake off before the pedal: rolls forward)": [
        (_driver_launch((0.0,), (-0.05,), "-dn5"), m, {}) for m in LAUNCH_MASSES
    ],
    "launch class: foot of a hill over time (driver; 0->6 % over 2 s from 1 s / 3 s after the launch)": [
        (_driver_launch((0.0, 2.0 + dt, 4.0 + dt), (0.0, 0.0, SIN6), f"-foot{dt:.0f}s"), m, {})
        for dt in (1.0, 3.0)
        for m in LAUNCH_MASSES
    ],
    "launch class: foot of a hill over distance (driver; 0->6 % over 10 m from 2 m / 10 m)": [
        (OverDistance(_drv_launch_grade, (0.0, x0, x0 + 10.0), (0.0, 0.0, SIN6), f"-foot{x0:.0f}m"), m, {})
        for x0 in (2.0, 10.0)
        for m in LAUNCH_MASSES
    ],
    "launch class: foot of a downhill over distance (driver; 0->-6 % over 10 m from 2 m / 10 m)": [
        (OverDistance(_drv_launch_grade, (0.0, x0, x0 + 10.0), (0.0, 0.0, -SIN6), f"-down{x0:.0f}m"), m, {})
        for x0 in (2.0, 10.0)
        for m in LAUNCH_MASSES
    ],
    "launch class: crest over distance (driver; 6 % -> 0 over 10 m from 2 m / 10 m)": [
        (OverDistance(_drv_launch_grade, (0.0, x0, x0 + 10.0), (SIN6, SIN6, 0.0), f"-crest{x0:.0f}m"), m, {})
        for x0 in (2.0, 10.0)
        for m in LAUNCH_MASSES
    ],
    "launch class: foot of a hill over distance (gentle pedal 0->20 % over 5 s; 6 % from 2 m / 10 m)": [
        (OverDistance(_gentle_launch_grade, (0.0, x0, x0 + 10.0), (0.0, 0.0, SIN6), f"gentle-foot{x0:.0f}m"), m, {})
        for x0 in (2.0, 10.0)
        for m in LAUNCH_MASSES
    ],
    "launch class: control: gentle pedal 0->20 % over 5 s from 1 s, flat (the foot-of-hill launches without the hill)": [
        (_pedal_launch((0.0, 1.0, 6.0, 13.0), (0.0, 0.0, 20.0, 80.0), tag="gentle-from1s"), m, {})
        for m in LAUNCH_MASSES
    ],
    "launch class: gentle pedal into a vertical curve (grade rising 0.2 %/m from the start, 0->6 % over 30 m)": [
        (OverDistance(_gentle_launch_grade, (0.0, 30.0), (0.0, SIN6), "gentle-curve"), m, {}) for m in LAUNCH_MASSES
    ],
    "launch class: creeping launch (pedal 0->8 % over 10 s, flat)": [
        (_pedal_launch((0.0, 1.0, 11.0), (0.0, 0.0, 8.0), tag="creep-8pct"), m, {}) for m in LAUNCH_MASSES
    ],
    "launch class: gentle launch on a 3 % grade (brake off at 1 s as the pedal starts, 0->20 % over 3 s)": [
        (
            _pedal_launch(
                (0.0, 1.0, 4.0, 12.0),
                (0.0, 0.0, 20.0, 60.0),
                brake_t_s=(0.0, 1.0, 1.2),
                brake_pct=(30.0, 30.0, 0.0),
                grade_sin=(g,),
                tag=f"gentle-{'up' if g > 0 else 'dn'}3",
            ),
            m,
            {},
        )
        for g in (0.03, -0.03)
        for m in LAUNCH_MASSES
    ],
    "launch class: slow foot change on 5 % (brake off 1.0-1.2 s, pedal 0->30 % from 1.7 s: rolls back / forward first)": [
        (
            _pedal_launch(
                (0.0, 1.7, 3.7, 12.0),
                (0.0, 0.0, 30.0, 60.0),
                brake_t_s=(0.0, 1.0, 1.2),
                brake_pct=(30.0, 30.0, 0.0),
                grade_sin=(g,),
                tag=f"slowfoot-{'up' if g > 0 else 'dn'}5",
            ),
            m,
            {},
        )
        for g in (0.05, -0.05)
        for m in LAUNCH_MASSES
    ],
    "launch class: two-foot hill start on 5 % (brake held while the pedal rises 1->3 s, released at 2 s)": [
        (
            _pedal_launch(
                (0.0, 1.0, 3.0, 12.0),
                (0.0, 0.0, 40.0, 60.0),
                brake_t_s=(0.0, 2.0, 2.2),
                brake_pct=(30.0, 30.0, 0.0),
                grade_sin=(0.05,),
                tag="twofoot-up5",
            ),
            m,
            {},
        )
        for m in LAUNCH_MASSES
    ],
    "launch class: pedal launch while the gradient rises over time from the start (0->10 % / 0->-6 % over 10 s from 0 s / 2 s)": [
        (
            _pedal_launch(
                (0.0, 1.0, 6.0, 15.0),
                (0.0, 0.0, 30.0, 80.0),
                grade_t_s=(0.0, t0, t0 + 10.0),
                grade_sin=(0.0, 0.0, g),
                tag=f"rising-grade-{t0:.0f}s{'+' if g > 0 else '-'}",
            ),
            m,
            {},
        )
        for t0 in (0.01, 2.0)
        for g in (0.10, -0.06)
        for m in (8000.0, 15000.0, 22000.0)
    ],
    # the road classes above at distances, lengths and grades they were not tuned on (the foot of a dock
    # ramp 8 % over 5 m included): what another engineer's road would show
    "launch class: road steps off the tuned ones (driver / gentle pedal; 0->4 %, 0->8 %, 0->-5 %, 5 %->0 over 5 / 20 m from 5 / 15 / 25 m)": [
        (
            OverDistance(mk, (0.0, x0, x0 + ln), (g0, g0, g1), f"{kind}-{tag}@{x0:.0f}+{ln:.0f}"),
            m,
            {},
        )
        for x0 in (5.0, 15.0, 25.0)
        for ln in (5.0, 20.0)
        for g0, g1, tag in ((0.0, 0.04, "up4"), (0.0, 0.08, "up8"), (0.0, -0.05, "dn5"), (0.05, 0.0, "cr5"))
        for kind, mk in (("d", _drv_launch_grade), ("g", _gentle_launch_grade))
        for m in (8000.0, 14000.0, 20000.0)
    ],
    "launch class: torque delay 25 / 35 ms, off the step grid (calibrated 20 ms), paper cases and driver launch": [
        (scn, m, dict(sensors=sens))
        for sens in (DELAY_25, DELAY_35)
        for scn, m in (("estimator-hill", 6800.0), ("estimator-flat", 22000.0), ("stop-and-go", 14400.0))
    ],
    "launch class: torque delay 30 / 50 ms (calibrated 20 ms), hill-10deg and driver launch": [
        (scn, m, dict(kw, sensors=sens))
        for sens in (DELAY_30, DELAY_50)
        for scn, kw in (("hill-10deg", {"strategy": "adaptive"}), ("stop-and-go", {}))
        for m in (6800.0, 14400.0, 22000.0)
    ],
}


def _f(x, fmt):
    return "    -  " if x is None else format(x, fmt)


def _pre_convergence_error(tr, conv_s):
    """Largest published gradient error before the mass converged to ±2 % (None: nothing published)."""
    t = tr["t_s"]
    sel = tr["grade_sin_est_valid"] > 0
    if conv_s is not None:
        sel &= t < conv_s
    if not sel.any():
        return None
    return float(np.max(np.abs(tr["grade_sin_est"][sel] - tr["grade_sin"][sel])))


def _published_after_relaunch(tr):
    """Largest published mass error (%) from the relaunch after the last load change (None: no change
    or nothing published after it)."""
    m = tr["mass_kg"]
    ch = np.nonzero(np.diff(m) != 0)[0]
    if ch.size == 0:
        return None
    c = int(ch[-1]) + 1
    moving = np.nonzero(tr["speed_kmh"][c:] > 0.5)[0]
    if moving.size == 0:
        return None
    sel = np.zeros(m.size, dtype=bool)
    sel[c + int(moving[0]) :] = True
    sel &= tr["mass_est_valid"] > 0
    if not sel.any():
        return None
    return float(np.max(np.abs(tr["mass_est_kg"][sel] - m[sel]) / m[sel]) * 100.0)


def _published_z_max(tr, from_s=-np.inf):
    """Largest |published mass error| / stated 1σ (``mass_est_std_kg``) over the run from ``from_s`` on
    (None: nothing published): whether the σ the trace states covers the error it makes."""
    valid = (tr["mass_est_valid"] > 0) & (tr["mass_est_std_kg"] > 0) & (tr["t_s"] >= from_s)
    if not valid.any():
        return None
    z = np.abs(tr["mass_est_kg"][valid] - tr["mass_kg"][valid]) / tr["mass_est_std_kg"][valid]
    return float(np.max(z))


def launch_fit_diagnostics(trace, dt_s=0.01, calibration=None):
    """What the launch fit did in a run, from the TCU's measurements (same compiled estimator).

    Returns a dict: ``src`` ("LF" when the first published mass was a launch-fit hand-over, "KF" when
    the filter published it, "-" when none), ``lf_s`` (first hand-over, s after moving), ``lf_err``
    (its mass error, %), ``lf_last`` (the first launch window's last fit when it handed nothing over:
    relative σ in %, residual RMS in noise units, samples), ``replay_ok`` (the replay publishes the
    trace's mass: the diagnosis is of the run shown).
    """
    dc = calibration if calibration is not None else default_calibration()
    log = measurements_from_trace(trace)
    sig = estimate_log(log, cal=dc.estimator, veh=dc.vehicle, dt_s=dt_s)
    d = {
        "ready": sig["launch_fit_ready"],
        "fit_mass_kg": sig["launch_fit_mass_kg"],
        "fit_sd_rel": sig["launch_fit_rel_std"],
        "fit_rms": sig["launch_fit_rms"],
        "fit_n": sig["launch_fit_samples"],
        "fit_done": sig["launch_fit_done"],
        "mass_kg": sig["mass_est_kg"],
    }
    m_true = trace["mass_kg"]
    est = trace["mass_est_kg"]
    valid = trace["mass_est_valid"] > 0
    replay_ok = bool(np.allclose(np.where(valid, est, 0.0), np.nan_to_num(d["mass_kg"]), rtol=1e-9, atol=1e-6))
    moving = np.nonzero(trace["speed_kmh"] > 0.5)[0]
    i_move = int(moving[0]) if moving.size else 0
    ready = d["ready"] > 0
    rise = np.nonzero(ready & ~np.concatenate(([False], ready[:-1])))[0]
    # a hand-over: the published mass is the fit's (clipped to the calibrated range) at that step
    hand = [
        int(k)
        for k in rise
        if np.isfinite(d["mass_kg"][k])
        and abs(d["mass_kg"][k] - d["fit_mass_kg"][k]) < 1e-6 * d["fit_mass_kg"][k] + 1e-3
    ]
    pub = np.nonzero(valid)[0]
    src = "-"
    if pub.size:
        src = "LF" if hand and hand[0] == int(pub[0]) else "KF"
    res = {
        "src": src,
        "lf_s": None,
        "lf_err": None,
        "lf_sd": None,
        "lf_last": "",
        "replay_ok": replay_ok,
        "refuted": int(sig["mass_refuted"][-1]) + int(sig["road_refuted"][-1]),
    }
    if hand:
        k = hand[0]
        res["lf_s"] = (k - i_move) * dt_s
        res["lf_err"] = (d["fit_mass_kg"][k] - m_true[k]) / m_true[k] * 100.0
        res["lf_sd"] = d["fit_sd_rel"][k] * 100.0
    else:
        # the first window that closed after moving: its last fit
        done = np.nonzero(
            (d["fit_done"] > 0) & (np.arange(len(log)) > i_move) & (d["fit_n"] > 0) & np.isfinite(d["fit_mass_kg"])
        )[0]
        if done.size:
            k = int(done[0])
            res["lf_last"] = (
                f"sd{d['fit_sd_rel'][k] * 100:.1f}%/rms{d['fit_rms'][k]:.2f}/n{d['fit_n'][k]:.0f}"
                f"/m{(d['fit_mass_kg'][k] - m_true[k]) / m_true[k] * 100:+.0f}%"
            )
    return res


def run_case(scn, mass, kw, seed):
    if isinstance(scn, OverDistance):
        scenario = scn.build(mass)
    else:
        scenario = scn(mass) if callable(scn) else scn
    r = simulate(scenario, mass_kg=None if (callable(scn) or isinstance(scn, OverDistance)) else mass, seed=seed, **kw)
    m, tr = r.metrics, r.trace
    valid = tr["mass_est_valid"] > 0
    at_pub = None
    if valid.any():
        k = int(np.argmax(valid))
        at_pub = float((tr["mass_est_kg"][k] - tr["mass_kg"][k]) / tr["mass_kg"][k] * 100.0)
    g_pub = tr["grade_sin_est_valid"] > 0
    g_worst_t = None
    if g_pub.any():
        e = np.where(g_pub, np.abs(tr["grade_sin_est"] - tr["grade_sin"]), -1.0)
        g_worst_t = float(tr["t_s"][int(np.argmax(e))])
    row = {
        "t2": m["mass_time_to_2pct_after_moving_s"],
        "pub": m["mass_valid_from_s"],
        "mfin": m["mass_error_final_pct"],
        "mpub": m["mass_error_published_max_pct"],
        "at_pub": at_pub,
        "gmax": m["grade_error_published_max_sin"],
        "g_at": g_worst_t,
        "grms": m["grade_error_published_rms_sin"],
        "pre": _pre_convergence_error(tr, m["mass_convergence_time_s"]),
        "share": m["grade_valid_share"],
        "relearn": (m.get("mass_relearn_s") or [None])[0],
        "m_aft": _published_after_relaunch(tr),
        "label": r.summary["scenario"],
        "mass": r.summary["mass_kg"],
        "rollback_m": float(-min(np.min(np.cumsum(np.minimum(tr["speed_kmh"], 0.0) / 3.6 * 0.01)), 0.0)),
        "gz3": real_drives.grade_beyond(tr),
        "zmax": _published_z_max(tr),
        "zend": _published_z_max(tr, from_s=tr["t_s"][-1] - 10.0),
        "nan": bool(np.any(np.isnan(tr["mass_est_kg"][valid])) or np.any(np.isnan(tr["grade_sin_est"][g_pub]))),
    }
    row.update(launch_fit_diagnostics(tr, calibration=kw.get("calibration")))
    return row


def _calibration_overrides(items):
    """``paper-default`` with the ``NAME=VALUE`` scalar parameters changed, as the typed calibration
    (None: no change). Unknown names and non-scalar parameters are refused."""
    if not items:
        return None
    from backend.tcu.calibration import from_dataset
    from backend.tcu.defaults import paper_default_dataset

    ds = paper_default_dataset()
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in ds.parameters:
            raise SystemExit(f"--set {item!r}: expected NAME=VALUE with NAME a parameter of paper-default")
        par = ds.parameters[name]
        if np.ndim(par.values) != 0:
            raise SystemExit(f"--set {name}: only scalar parameters can be set here")
        par.values = float(value)
        print(f"calibration: {name} = {float(value):g}")
    return from_dataset(ds)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="paper cases and hill-10deg only")
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: seed 0, the paper cases only")
    ap.add_argument("--only", default="", help="classes whose name contains this text only (e.g. 'load change')")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="run with this scalar calibration parameter changed from paper-default (repeatable)",
    )
    args = ap.parse_args()
    if args.smoke:
        args.seeds, args.quick, args.only = 1, True, args.only or "paper"
    overrides = _calibration_overrides(args.set)
    simulate("estimator-hill")  # compile / load the kernel
    hdr = (
        f"{'case':24s} {'seed':>4s} {'t2%':>6s} {'pub_s':>6s} {'m_fin%':>6s} {'m_pub%':>6s} {'g_max':>7s} "
        f"{'g_rms':>7s} {'pre':>7s} {'share':>5s} {'relearn':>7s} {'m_aft%':>6s} "
        f"{'m@pub%':>6s} {'g_at_s':>6s} {'src':>3s} {'lf_s':>5s} {'lf_err%':>7s} {'lf_sd%':>6s} {'roll_m':>6s} {'z_max':>5s}  lf_refused"
    )
    summaries = []
    for cls, cases in CLASSES.items():
        if args.quick and not cls.startswith(("paper", "hill-10deg")):
            continue
        if args.only and args.only not in cls:
            continue
        print(f"\n## {cls}\n{hdr}")
        rows = []
        for scn, mass, kw in cases:
            if overrides is not None:
                kw = dict(kw, calibration=overrides)
            for seed in range(args.seeds):
                row = run_case(scn, mass, kw, seed)
                rows.append(row)
                print(
                    f"{row['label'][:16] + '@' + format(row['mass'] / 1000, '.1f') + 't':24s} {seed:4d} "
                    f"{_f(row['t2'], '6.2f')} {_f(row['pub'], '6.2f')} {_f(row['mfin'], '6.2f')} "
                    f"{_f(row['mpub'], '6.2f')} {_f(row['gmax'], '7.4f')} {_f(row['grms'], '7.4f')} "
                    f"{_f(row['pre'], '7.4f')} {_f(row['share'], '5.2f')} {_f(row['relearn'], '7.2f')} "
                    f"{_f(row['m_aft'], '6.2f')} {_f(row['at_pub'], '6.2f')} {_f(row['g_at'], '6.2f')} "
                    f"{row['src']:>3s} {_f(row['lf_s'], '5.2f')} {_f(row['lf_err'], '7.2f')} {_f(row['lf_sd'], '6.2f')} "
                    f"{row['rollback_m']:6.2f} {_f(row['zmax'], '5.1f')}  {row['lf_last']}"
                    + ("" if row["replay_ok"] else "  [replay differs from the run]")
                    + ("  [NaN published]" if row["nan"] else "")
                    + (f"  [refuted {row['refuted']}x]" if row["refuted"] else "")
                )
        summaries.append((cls, rows))
    print(
        "\nsummary per class: runs | mass ±2 % reached (median / worst s after moving) | published mass error max | "
        "published gradient max / rms | worst published before convergence"
    )
    for cls, rows in summaries:
        t2 = [r["t2"] for r in rows if r["t2"] is not None]
        gm = [r["gmax"] for r in rows if r["gmax"] is not None]
        gr = [r["grms"] for r in rows if r["grms"] is not None]
        mp = [r["mpub"] for r in rows if r["mpub"] is not None]
        pre = [r["pre"] for r in rows if r["pre"] is not None]
        rl = [r["relearn"] for r in rows if r["relearn"] is not None]
        ma = [r["m_aft"] for r in rows if r["m_aft"] is not None]
        zs = [r["zmax"] for r in rows if r["zmax"] is not None]
        print(
            f"  {cls}: {len(rows)} runs | {len(t2)}/{len(rows)} "
            f"({np.median(t2) if t2 else float('nan'):.2f} / {max(t2) if t2 else float('nan'):.2f} s) | "
            f"{max(mp) if mp else float('nan'):.2f} % | {max(gm) if gm else float('nan'):.4f} / "
            f"{max(gr) if gr else float('nan'):.4f} | {max(pre) if pre else float('nan'):.4f}"
            + (f" | relearn {min(rl):.2f}-{max(rl):.2f} s ({len(rl)}/{len(rows)})" if rl or "load" in cls else "")
            + (f" | published after the relaunch max {max(ma):.2f} %" if ma else "")
            + f" | launch-fit hand-over first {sum(r['src'] == 'LF' for r in rows)}/{len(rows)}"
            + f" | z max {max(zs) if zs else float('nan'):.1f}, runs z > 3: {sum(z > 3.0 for z in zs)}"
            + f" (in the last 10 s: {sum((r['zend'] or 0.0) > 3.0 for r in rows)})"
            + f" | runs a test (shift, launch or road) refuted the mass in: {sum(r['refuted'] > 0 for r in rows)}"
            + f" | gradient beyond 3σ in {100.0 * sum(r['gz3'][0] for r in rows) / max(sum(r['gz3'][1] for r in rows), 1):.2f} %"
            " of published samples (a Gaussian: 0.27 %)"
            + f" | FAIL mass > 3 %: {sum((r['mpub'] or 0.0) > 3.0 for r in rows)},"
            f" gradient > 0.015: {sum((r['gmax'] or 0.0) > 0.015 for r in rows)}, NaN: {sum(r['nan'] for r in rows)}"
        )
    # the drives trucks really do: whole delivery and collection rounds (bench/real_drives.py)
    if not args.quick and (not args.only or args.only in "real drives"):
        real_drives.run(seeds=min(args.seeds, 2), calibration=overrides)
    # speed: a 60 s run against the same run without the estimators' work being visible (reference:
    # the baseline strategy, same kernel) — the ratio is what carries across machines
    for strategy in ("baseline", "adaptive"):
        simulate("hill-10deg", strategy=strategy)
    n_timed = 3 if args.smoke else 20
    t0 = time.perf_counter()
    for _ in range(n_timed):
        simulate("hill-10deg", strategy="baseline")
    t_base = (time.perf_counter() - t0) / n_timed
    t0 = time.perf_counter()
    for _ in range(n_timed):
        simulate("hill-10deg", strategy="adaptive")
    t_adp = (time.perf_counter() - t0) / n_timed
    print(
        f"\nwarm 60 s / 6,000-step run: baseline {t_base * 1000:.1f} ms, adaptive {t_adp * 1000:.1f} ms "
        f"(ratio {t_adp / t_base:.2f}; target ≤ 20 ms)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
