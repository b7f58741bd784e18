"""Fuzzy shift-point offset (section 4): estimated mass and gradient → offset of the economic shift points.

A Mamdani system defined with scikit-fuzzy: triangular sets ``S/M/B`` on mass and on gradient,
``VS/S/M/B/VB`` on the offset, the 3×3 rule table of Table 2, ``min`` for AND and implication,
``max`` for aggregation, centroid defuzzification.  Everything about it is calibration data
(``Dataset.fuzzy``, a :class:`calib_store.model.FuzzySystem`); the defaults are
:func:`default_fuzzy_system`.

Two evaluations that agree:

* :func:`control_system` builds the reference ``skfuzzy.control.ControlSystem`` from a
  ``FuzzySystem`` (its universes are sampled at the system's ``output_resolution`` and contain every
  set breakpoint, so the sampled triangles are the exact ones);
* :func:`evaluate` is the vectorised evaluation used to compile the map: memberships with
  ``skfuzzy.trimf`` and the centroid of the aggregated (piecewise-linear) output set integrated
  exactly — between all its kinks, which are known in closed form.  ``compute()`` of the control
  system approximates the same integral on its sampled universe; both agree to about 1e-4 km/h.

:func:`compile_offset_map` evaluates the system on a grid into the map ``FZY_OffsetMap`` (mass axis ×
gradient axis, km/h, ``derived``), which the TCU interpolates bilinearly every step
(``backend.tcu.adaptive.offset_kmh``): a TCU does not run a fuzzy engine every 10 ms.  The grid
holds every set breakpoint plus 97 uniform points per axis (99 × 99 with the defaults), refined
further if an edited system needs it: the surface has kinks inside the cells (where ``min`` and
``max`` switch), so a coarse map misses by more than 0.05 km/h (61 × 81: 0.055 km/h); with the default
system the largest miss against ``compute()`` on 200,000 random points is 0.036 km/h.  (A
min–max–centroid surface is monotone in mass and gradient only up to a ripple of at most 0.003 km/h
where a set's foot lies on another set's slope.)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from backend.truck.params import table_map
from calib_store.model import Dataset, FuzzySet, FuzzySystem, FuzzyVariable, Parameter

GROUP = "AdaptiveShift"
OFFSET_MAP = "FZY_OffsetMap"
MAP_MASS_POINTS = 97
"""Uniform points of the map's mass axis (every 158 kg; the set breakpoints are added)."""
MAP_GRADE_POINTS = 97
"""Uniform points of the map's gradient axis (every 0.0021 sin α; the set breakpoints are added)."""
MAP_TOLERANCE_KMH = 0.035
"""Largest interpolation error accepted on the check grid (thirds of every cell), km/h."""
MAP_MAX_POINTS = 400
"""Upper bound of the points of either map axis."""
INPUT_RESOLUTION = {"mass": 10.0, "grade": 1e-4}
"""Sampling step of the input universes of the reference ``skfuzzy.control`` system (kg, sin α)."""


def default_fuzzy_system() -> FuzzySystem:
    """The paper's fuzzy system (Figs. 9–11, Table 2) with ShiftCal's documented choices.

    Mass on [6,800, 22,000] kg: ``S`` (6,800, 6,800, 14,400), ``M`` (9,000, 14,400, 19,800),
    ``B`` (14,400, 22,000, 22,000).  Gradient on [0, 0.2] sin α: ``S`` (0, 0, 0.1),
    ``M`` (0.03, 0.1, 0.17), ``B`` (0.1, 0.2, 0.2).  The sets peak at the centres of the paper's
    universes; the feet of the ``M`` sets are pulled in (9,000 kg, 0.03 sin α) so that the corner
    below 9,000 kg and 0.03 sin α fires the ``S``/``S`` rule alone: there the offset is exactly the
    centroid of ``VS``, 0 km/h, whatever the noise of the estimates (an unloaded truck on a flat road
    keeps the economic schedule; the estimators' errors at 6.8 t are within ±200 kg and
    ±0.015 sin α).  ``B`` keeps its foot at 14,400 kg and 0.1 sin α.

    Offset on [-4, 20] km/h (not given in the paper): ``VS`` (-4, 0, 4) centred on 0, then one set
    every 4 km/h up to ``VB`` (12, 16, 20).  With the rule table this gives 8 km/h for a loaded truck
    on a flat road (its 1→2 point at 80 % pedal moves from 18 to 26 km/h, reached on the 10° hill
    only once the hill has eased, at about 38 s as in the paper) and 16 km/h at 22 t on a 0.2 slope.
    ``output_resolution`` 0.05 km/h is the sampling step of the reference control system's output
    universe.
    """
    mass = FuzzyVariable(
        name="mass",
        unit="kg",
        universe=(6800.0, 22000.0),
        sets=[
            FuzzySet(name="S", a=6800.0, b=6800.0, c=14400.0),
            FuzzySet(name="M", a=9000.0, b=14400.0, c=19800.0),
            FuzzySet(name="B", a=14400.0, b=22000.0, c=22000.0),
        ],
    )
    grade = FuzzyVariable(
        name="grade",
        unit="sin",
        universe=(0.0, 0.2),
        sets=[
            FuzzySet(name="S", a=0.0, b=0.0, c=0.1),
            FuzzySet(name="M", a=0.03, b=0.1, c=0.17),
            FuzzySet(name="B", a=0.1, b=0.2, c=0.2),
        ],
    )
    offset = FuzzyVariable(
        name="offset",
        unit="km/h",
        universe=(-4.0, 20.0),
        sets=[
            FuzzySet(name="VS", a=-4.0, b=0.0, c=4.0),
            FuzzySet(name="S", a=0.0, b=4.0, c=8.0),
            FuzzySet(name="M", a=4.0, b=8.0, c=12.0),
            FuzzySet(name="B", a=8.0, b=12.0, c=16.0),
            FuzzySet(name="VB", a=12.0, b=16.0, c=20.0),
        ],
    )
    rules = [["VS", "S", "M"], ["S", "M", "B"], ["M", "B", "VB"]]
    return FuzzySystem(mass=mass, grade=grade, offset=offset, rules=rules, output_resolution=0.05)


# ---------------------------------------------------------------- validation
def validate(fs: FuzzySystem) -> None:
    """Check that ``fs`` is a usable Mamdani system.

    Raises
    ------
    ValueError
        Naming the variable, set or rule cell: a universe with ``lo >= hi``, a set with
        ``a <= b <= c`` violated or outside its universe's reach, duplicate set names, input
        universes not covered by the sets (some input would fire no rule), a rule table that is
        not ``len(grade.sets)`` rows × ``len(mass.sets)`` columns or names an unknown output set,
        a non-positive output resolution.
    """
    for key, var in (("mass", fs.mass), ("grade", fs.grade), ("offset", fs.offset)):
        lo, hi = (float(v) for v in var.universe)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"fuzzy.{key}.universe: need lo < hi, got {var.universe}")
        if not var.sets:
            raise ValueError(f"fuzzy.{key}.sets: no sets")
        names = [s.name for s in var.sets]
        if len(set(names)) != len(names):
            raise ValueError(f"fuzzy.{key}.sets: duplicate set names {names}")
        for s in var.sets:
            if not (s.a <= s.b <= s.c) or not np.all(np.isfinite([s.a, s.b, s.c])):
                raise ValueError(f"fuzzy.{key}.sets[{s.name}]: need a <= b <= c, got ({s.a}, {s.b}, {s.c})")
            if s.c < lo or s.a > hi:
                raise ValueError(
                    f"fuzzy.{key}.sets[{s.name}]: ({s.a}, {s.b}, {s.c}) lies outside the universe [{lo}, {hi}]"
                )
        if key != "offset":
            x = _axis_points(var, 2001)
            if np.any(_memberships(var, x).max(axis=0) <= 0.0):
                bad = x[np.argmax(_memberships(var, x).max(axis=0) <= 0.0)]
                raise ValueError(f"fuzzy.{key}.sets: the sets do not cover the universe (no set at {bad:g})")
    if len(fs.rules) != len(fs.grade.sets) or any(len(r) != len(fs.mass.sets) for r in fs.rules):
        raise ValueError(
            f"fuzzy.rules: need {len(fs.grade.sets)} rows (gradient sets) × {len(fs.mass.sets)} columns (mass sets)"
        )
    out_names = {s.name for s in fs.offset.sets}
    for i, row in enumerate(fs.rules):
        for j, name in enumerate(row):
            if name not in out_names:
                raise ValueError(
                    f"fuzzy.rules[{i}][{j}]: {name!r} is not an offset set ({', '.join(sorted(out_names))})"
                )
    if not (fs.output_resolution > 0) or fs.output_resolution > (fs.offset.universe[1] - fs.offset.universe[0]):
        raise ValueError(
            f"fuzzy.output_resolution: must be > 0 and below the offset universe width, got {fs.output_resolution}"
        )


# ---------------------------------------------------------------- evaluation
def _memberships(var: FuzzyVariable, x: np.ndarray) -> np.ndarray:
    """Membership of each point of ``x`` (clipped to the universe) in each set: ``(n_sets, x.size)``."""
    import skfuzzy as fuzz

    lo, hi = var.universe
    xc = np.clip(np.asarray(x, float), lo, hi)
    return np.array([fuzz.trimf(xc, [s.a, s.b, s.c]) for s in var.sets])


def rule_strengths(fs: FuzzySystem, mass_kg, grade_sin) -> dict[str, np.ndarray]:
    """Activation (cut) of each output set at the points: ``max`` over its rules of ``min(μ_grade, μ_mass)``.

    Inputs outside a universe are clipped to it (as ``skfuzzy.control`` does).
    """
    m = np.atleast_1d(np.asarray(mass_kg, float)).ravel()
    g = np.atleast_1d(np.asarray(grade_sin, float)).ravel()
    mu_m = _memberships(fs.mass, m)
    mu_g = _memberships(fs.grade, g)
    cuts = {s.name: np.zeros(m.size) for s in fs.offset.sets}
    for i, row in enumerate(fs.rules):
        for j, name in enumerate(row):
            np.maximum(cuts[name], np.minimum(mu_g[i], mu_m[j]), out=cuts[name])
    return cuts


def _edges(fs: FuzzySystem) -> list[tuple[float, float, float, float]]:
    """Straight edges of the output triangles as ``(x0, x1, slope, intercept)`` (μ = slope·x + intercept)."""
    out = []
    for s in fs.offset.sets:
        if s.b > s.a:
            k = 1.0 / (s.b - s.a)
            out.append((s.a, s.b, k, -k * s.a))
        if s.c > s.b:
            k = -1.0 / (s.c - s.b)
            out.append((s.b, s.c, k, -k * s.c))
    return out


def _edge_crossings(fs: FuzzySystem) -> list[float]:
    """Abscissae where two output-set edges cross (kinks of the aggregated output set)."""
    out = []
    edges = _edges(fs)
    for i, (a0, a1, ka, ca) in enumerate(edges):
        for b0, b1, kb, cb in edges[i + 1 :]:
            if ka != kb:
                x = (cb - ca) / (ka - kb)
                if max(a0, b0) <= x <= min(a1, b1):
                    out.append(x)
    return out


def evaluate(fs: FuzzySystem, mass_kg, grade_sin) -> np.ndarray:
    """Offset (km/h) of the fuzzy system at the points ``(mass_kg, grade_sin)`` (broadcast arrays).

    Mamdani with ``min``/``max``; the centroid of the aggregated output set
    ``μ(u) = max_k min(cut_k, trimf_k(u))`` on the offset universe is integrated exactly: ``μ`` is
    linear between its kinks, which are the set breakpoints, the points where an edge reaches a cut,
    and the crossings of two edges — all collected per point, sorted, and integrated segment by
    segment.
    """
    m, g = np.broadcast_arrays(np.asarray(mass_kg, float), np.asarray(grade_sin, float))
    shape = m.shape
    m, g = m.ravel(), g.ravel()
    out = np.empty(m.size)
    for i in range(0, m.size, _CHUNK):
        out[i : i + _CHUNK] = _evaluate_flat(fs, m[i : i + _CHUNK], g[i : i + _CHUNK])
    return out.reshape(shape)


_CHUNK = 2048


def _evaluate_flat(fs: FuzzySystem, m: np.ndarray, g: np.ndarray) -> np.ndarray:
    cuts_by_name = rule_strengths(fs, m, g)
    names = [s.name for s in fs.offset.sets]
    cuts = np.ascontiguousarray(np.stack([cuts_by_name[n] for n in names], axis=1))  # (n, n_sets)
    lo, hi = (float(v) for v in fs.offset.universe)
    # fixed candidate kinks: universe ends, set breakpoints, crossings of two edges
    fixed = np.asarray(
        [lo, hi] + [float(v) for s in fs.offset.sets for v in (s.a, s.b, s.c)] + _edge_crossings(fs), dtype=float
    )
    edges = _edges(fs)
    # the sets overlapping each edge: only their cuts can make a kink on it (where the plateau of a
    # clipped set meets the edge)
    near = np.asarray([[s.a < x1 and s.c > x0 for s in fs.offset.sets] for x0, x1, _, _ in edges], dtype=np.bool_)
    abc = np.asarray([[s.a, s.b, s.c] for s in fs.offset.sets], dtype=float)
    out = _centroids(
        cuts,
        fixed,
        np.asarray(edges, dtype=float).reshape(-1, 4),
        near.reshape(len(edges), len(fs.offset.sets)),
        abc,
        lo,
        hi,
    )
    if np.any(~np.isfinite(out)):
        raise ValueError("fuzzy system: no rule fires at some input (the sets must cover the universes)")
    return out


@njit(cache=True, inline="always", error_model="numpy")
def _trimf(x, a, b, c):
    """``skfuzzy.trimf`` at one point (same cases: open ramps, exactly 1 at the peak)."""
    if x == b:
        return 1.0
    if a != b and a < x < b:
        return (x - a) / (b - a)
    if b != c and b < x < c:
        return (c - x) / (c - b)
    return 0.0


@njit(cache=True, error_model="numpy")
def _centroids(cuts, fixed, edges, near, abc, lo, hi):
    """Exact centroid of ``μ(u) = max_k min(cut_k, trimf_k(u))`` per point (row of ``cuts``).

    ``μ`` is linear between the candidate kinks (``fixed``, plus where each edge reaches the cut of a
    set near it), so trapezoids over the sorted candidates integrate area and moment exactly.
    """
    n, n_sets = cuts.shape
    n_edges = edges.shape[0]
    n_cand = fixed.size
    for e in range(n_edges):
        for k in range(n_sets):
            if near[e, k]:
                n_cand += 1
    xs = np.empty(n_cand)
    mu = np.empty(n_cand)
    out = np.empty(n)
    for i in range(n):
        j = 0
        for q in range(fixed.size):
            xs[j] = min(max(fixed[q], lo), hi)
            j += 1
        for e in range(n_edges):
            x0, x1, kk, c = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
            for k in range(n_sets):
                if near[e, k]:
                    x = min(max((cuts[i, k] - c) / kk, x0), x1)
                    xs[j] = min(max(x, lo), hi)
                    j += 1
        xs.sort()
        for q in range(n_cand):
            v = 0.0
            for k in range(n_sets):
                v = max(v, min(_trimf(xs[q], abc[k, 0], abc[k, 1], abc[k, 2]), cuts[i, k]))
            mu[q] = v
        area = 0.0
        moment = 0.0
        for q in range(n_cand - 1):
            dx = xs[q + 1] - xs[q]
            y0, y1 = mu[q], mu[q + 1]
            area += dx * (y0 + y1) / 2.0
            moment += dx * (y0 * (2.0 * xs[q] + xs[q + 1]) + y1 * (xs[q] + 2.0 * xs[q + 1])) / 6.0
        out[i] = moment / area if area > 0.0 else np.nan
    return out


def control_system(fs: FuzzySystem):
    """The reference ``skfuzzy.control.ControlSystem`` of ``fs`` (antecedents ``mass``, ``grade``;
    consequent ``offset``).

    Universes: the input universes sampled every ``INPUT_RESOLUTION`` (10 kg, 1e-4 sin α), the output
    universe every ``fs.output_resolution``; each also holds the set breakpoints (and the output the
    crossings of two set edges), so the sampled triangles and the aggregated set are the exact ones.
    skfuzzy's own defaults are kept where they match section 4: ``fmin`` AND, ``fmax`` OR and
    aggregation, ``centroid`` defuzzification.
    """
    from skfuzzy import control as ctrl

    validate(fs)
    import skfuzzy as fuzz

    def universe(var: FuzzyVariable, step: float, extra=()) -> np.ndarray:
        lo, hi = (float(v) for v in var.universe)
        n = int(round((hi - lo) / step)) + 1
        pts = [v for s in var.sets for v in (s.a, s.b, s.c) if lo <= v <= hi] + [x for x in extra if lo <= x <= hi]
        return np.union1d(np.linspace(lo, hi, n), pts)

    crossings = _edge_crossings(fs)
    mass = ctrl.Antecedent(universe(fs.mass, INPUT_RESOLUTION["mass"]), "mass")
    grade = ctrl.Antecedent(universe(fs.grade, INPUT_RESOLUTION["grade"]), "grade")
    offset = ctrl.Consequent(
        universe(fs.offset, float(fs.output_resolution), crossings), "offset", defuzzify_method="centroid"
    )
    for var, fv in ((mass, fs.mass), (grade, fs.grade), (offset, fs.offset)):
        for s in fv.sets:
            var[s.name] = fuzz.trimf(var.universe, [s.a, s.b, s.c])
    rules = [
        ctrl.Rule(grade[gs.name] & mass[ms.name], offset[fs.rules[i][j]])
        for i, gs in enumerate(fs.grade.sets)
        for j, ms in enumerate(fs.mass.sets)
    ]
    return ctrl.ControlSystem(rules)


def compute_reference(sim, mass_kg: float, grade_sin: float) -> float:
    """One ``ControlSystemSimulation.compute()`` of ``sim`` (from :func:`control_system`), km/h."""
    sim.input["mass"] = float(mass_kg)
    sim.input["grade"] = float(grade_sin)
    sim.compute()
    return float(sim.output["offset"])


# ---------------------------------------------------------------- compiled map
def _bilinear(x_axis: np.ndarray, y_axis: np.ndarray, table: np.ndarray, x: np.ndarray, y: np.ndarray):
    """Bilinear interpolation of ``table[iy, ix]`` on the grid ``x × y`` (numpy twin of ``adaptive.interp2``)."""
    ix = np.clip(np.searchsorted(x_axis, x, side="right") - 1, 0, x_axis.size - 2)
    iy = np.clip(np.searchsorted(y_axis, y, side="right") - 1, 0, y_axis.size - 2)
    tx = ((x - x_axis[ix]) / (x_axis[ix + 1] - x_axis[ix]))[None, :]
    ty = ((y - y_axis[iy]) / (y_axis[iy + 1] - y_axis[iy]))[:, None]
    t00 = table[np.ix_(iy, ix)]
    t01 = table[np.ix_(iy, ix + 1)]
    t10 = table[np.ix_(iy + 1, ix)]
    t11 = table[np.ix_(iy + 1, ix + 1)]
    return (t00 * (1 - tx) + t01 * tx) * (1 - ty) + (t10 * (1 - tx) + t11 * tx) * ty


def map_axes(
    fs: FuzzySystem,
    n_mass: int = MAP_MASS_POINTS,
    n_grade: int = MAP_GRADE_POINTS,
    tol_kmh: float = MAP_TOLERANCE_KMH,
    max_points: int = MAP_MAX_POINTS,
):
    """Axes of the compiled map, refined until bilinear interpolation meets ``tol_kmh``.

    Each axis holds ``n`` uniform points on its universe plus every set breakpoint (the surface has
    kinks there).  The surface also has kinks inside the cells (where ``min`` switches from one
    input's membership to the other's, and ``max`` from one rule to another), so the grid has to be
    fine: the map is checked against the exact surface at the thirds of every cell, and both
    densities grow by half (``n → 1.5·(n − 1) + 1``) until the largest miss is within ``tol_kmh`` or
    an axis would exceed ``max_points``. Growing by half rather than doubling keeps an edited
    system's map near the smallest grid that meets the tolerance.  ``tol_kmh`` (0.035) sits below the 0.05 km/h guarantee because the
    check grid only samples each cell (the true maximum is about 1.2 times the sampled one).
    """
    n_m, n_g = int(n_mass), int(n_grade)
    while True:
        mx, gx = _axis_points(fs.mass, n_m), _axis_points(fs.grade, n_g)
        grow_m, grow_g = (n_m - 1) * 3 // 2 + 1, (n_g - 1) * 3 // 2 + 1
        if map_check_error(fs, mx, gx) <= tol_kmh or max(grow_m, grow_g) > max_points:
            return mx, gx
        n_m, n_g = grow_m, grow_g


def map_check_error(fs: FuzzySystem, mass_axis: np.ndarray, grade_axis: np.ndarray) -> float:
    """Largest |bilinear map − exact surface| at the thirds of every cell of the grid, km/h."""
    table = evaluate(fs, *np.meshgrid(mass_axis, grade_axis))
    mc, gc = _thirds(mass_axis), _thirds(grade_axis)
    return float(np.abs(_bilinear(mass_axis, grade_axis, table, mc, gc) - evaluate(fs, *np.meshgrid(mc, gc))).max())


def _thirds(ax: np.ndarray) -> np.ndarray:
    d = np.diff(ax)
    return np.concatenate([np.column_stack([ax[:-1], ax[:-1] + d / 3.0, ax[:-1] + 2.0 * d / 3.0]).ravel(), ax[-1:]])


def _axis_points(var: FuzzyVariable, n: int) -> np.ndarray:
    lo, hi = (float(v) for v in var.universe)
    pts = [v for s in var.sets for v in (s.a, s.b, s.c) if lo <= v <= hi]
    ax = np.union1d(np.linspace(lo, hi, n), pts)
    # drop points closer than 1e-6 of the span to a neighbour (duplicates from rounding)
    keep = np.concatenate([[True], np.diff(ax) > 1e-6 * (hi - lo)])
    return ax[keep]


def compile_offset_map(
    fs: FuzzySystem, n_mass: int = MAP_MASS_POINTS, n_grade: int = MAP_GRADE_POINTS, tol_kmh: float = MAP_TOLERANCE_KMH
):
    """Evaluate ``fs`` on the map grid: ``(mass_axis_kg, grade_axis_sin, offset_kmh[grade, mass])``."""
    validate(fs)
    mass_axis, grade_axis = map_axes(fs, n_mass, n_grade, tol_kmh)
    mm, gg = np.meshgrid(mass_axis, grade_axis)
    return mass_axis, grade_axis, evaluate(fs, mm, gg)


def offset_map_parameter(fs: FuzzySystem) -> Parameter:
    """The compiled offset map as a (derived) calibration table ``FZY_OffsetMap``."""
    mass_axis, grade_axis, table = compile_offset_map(fs)
    return table_map(
        OFFSET_MAP,
        mass_axis,
        grade_axis,
        np.round(table, 5),
        unit="km/h",
        unit_x="kg",
        unit_y="sin",
        x_label="mass",
        y_label="gradient",
        group=GROUP,
        derived=True,
        description="shift-point offset compiled from the fuzzy system (mass × gradient); "
        "recomputed whenever the fuzzy system changes",
        min=-50.0,
        max=100.0,
    )


def with_compiled_offset_map(ds: Dataset) -> Dataset:
    """``ds`` with ``FZY_OffsetMap`` recompiled from its fuzzy system (the store's derive hook).

    Raises
    ------
    ValueError
        The fuzzy system is unusable (see :func:`validate`).
    """
    if ds.fuzzy is None:
        return ds
    params = dict(ds.parameters)
    params[OFFSET_MAP] = offset_map_parameter(ds.fuzzy)
    return ds.model_copy(update={"parameters": params})
