// Mamdani inference in the browser, for the live preview of the compiled offset map.
// Same definition as the server (scikit-fuzzy): triangular sets, min implication, max aggregation,
// centroid (discrete, Σ z·μ / Σ μ) over the output universe sampled at `output_resolution`.

/** Triangular membership trimf(x; a, b, c) as scikit-fuzzy defines it (shoulders when a == b or b == c). */
export function trimf(x, a, b, c) {
  if (x < a || x > c) return 0;
  if (x === b) return 1;
  if (x < b) return a === b ? 1 : (x - a) / (b - a);
  return b === c ? 1 : (c - x) / (c - b);
}

/** Membership of a crisp input in every set of a variable (input clamped to the universe). */
export function memberships(variable, x) {
  const [lo, hi] = variable.universe;
  const v = Math.min(hi, Math.max(lo, x));
  return variable.sets.map((s) => trimf(v, s.a, s.b, s.c));
}

/** Output universe samples lo, lo+res, …, hi. */
export function universe(variable, res) {
  const [lo, hi] = variable.universe;
  // as numpy.linspace(lo, hi, round((hi - lo) / res) + 1) on the server
  const n = Math.max(2, Math.round((hi - lo) / (res > 0 ? res : (hi - lo) / 200)) + 1);
  const z = new Float64Array(n);
  for (let i = 0; i < n; i += 1) z[i] = lo + ((hi - lo) * i) / (n - 1);
  return z;
}

/**
 * Builds an evaluator offset(mass_kg, grade_sin) for the fuzzy system `fz`.
 * Returns 0 where no rule fires (the aggregated output is empty), as the server does.
 */
export function compile(fz) {
  const z = universe(fz.offset, fz.output_resolution);
  const outIndex = new Map(fz.offset.sets.map((s, i) => [s.name, i]));
  // output membership curves sampled on z
  const outMu = fz.offset.sets.map((s) => Float64Array.from(z, (v) => trimf(v, s.a, s.b, s.c)));
  const rules = [];
  fz.rules.forEach((row, i) => row.forEach((name, j) => {
    const k = outIndex.get(name);
    if (k !== undefined) rules.push([i, j, k]);
  }));
  const agg = new Float64Array(z.length);
  return (massKg, gradeSin) => {
    const mg = memberships(fz.grade, gradeSin);
    const mm = memberships(fz.mass, massKg);
    // strongest firing per output set (max over rules), then clip and aggregate
    const fire = new Float64Array(fz.offset.sets.length);
    for (const [i, j, k] of rules) {
      const w = Math.min(mg[i] ?? 0, mm[j] ?? 0);
      if (w > fire[k]) fire[k] = w;
    }
    agg.fill(0);
    for (let k = 0; k < fire.length; k += 1) {
      const w = fire[k];
      if (w <= 0) continue;
      const mu = outMu[k];
      for (let n = 0; n < z.length; n += 1) {
        const v = mu[n] < w ? mu[n] : w;
        if (v > agg[n]) agg[n] = v;
      }
    }
    let num = 0; let den = 0;
    for (let n = 0; n < z.length; n += 1) { num += z[n] * agg[n]; den += agg[n]; }
    return den > 0 ? num / den : 0;
  };
}

/** Offset surface on breakpoints: rows follow `gradeAxis`, columns follow `massAxis`. */
export function surface(fz, massAxis, gradeAxis) {
  const f = compile(fz);
  return gradeAxis.map((g) => massAxis.map((m) => f(m, g)));
}

/** Problems a set definition has (a <= b <= c, inside the universe), as readable strings. */
export function checkVariable(v) {
  const out = [];
  const [lo, hi] = v.universe;
  if (!(hi > lo)) out.push(`${v.name}: universe upper bound must exceed the lower bound`);
  for (const s of v.sets) {
    if (!(s.a <= s.b && s.b <= s.c)) out.push(`${v.name}.${s.name}: needs a ≤ b ≤ c`);
    if (s.c < lo || s.a > hi) out.push(`${v.name}.${s.name}: lies outside the universe`);
  }
  return out;
}

/**
 * What changed between two fuzzy systems, as an engineer reviews it:
 * {sets: [{variable, set, old: {a, b, c} | null, new: {a, b, c} | null}], universes: [{variable, old, new}],
 *  rules: [{cell: [i, j], grade, mass, old, new}], resolution: {old, new} | null}.
 * Sets are matched by name (added/removed sets have old/new null); rule cells are named by the new system's
 * set names (gradient row, mass column).
 */
export function fuzzyDiff(a, b) {
  const out = { sets: [], universes: [], rules: [], resolution: null };
  if (!a || !b) return out;
  for (const key of ['mass', 'grade', 'offset']) {
    const va = a[key]; const vb = b[key];
    if (!va || !vb) continue;
    if (va.universe[0] !== vb.universe[0] || va.universe[1] !== vb.universe[1]) out.universes.push({ variable: key, old: va.universe, new: vb.universe });
    const pick = (s) => ({ a: s.a, b: s.b, c: s.c });
    const oldSets = new Map(va.sets.map((s) => [s.name, s]));
    const newSets = new Map(vb.sets.map((s) => [s.name, s]));
    for (const [name, s] of newSets) {
      const o = oldSets.get(name);
      if (!o) out.sets.push({ variable: key, set: name, old: null, new: pick(s) });
      else if (o.a !== s.a || o.b !== s.b || o.c !== s.c) out.sets.push({ variable: key, set: name, old: pick(o), new: pick(s) });
    }
    for (const [name, o] of oldSets) if (!newSets.has(name)) out.sets.push({ variable: key, set: name, old: pick(o), new: null });
  }
  const rows = Math.max(a.rules.length, b.rules.length);
  for (let i = 0; i < rows; i += 1) {
    const ra = a.rules[i] || []; const rb = b.rules[i] || [];
    for (let j = 0; j < Math.max(ra.length, rb.length); j += 1) {
      if (ra[j] !== rb[j]) {
        out.rules.push({ cell: [i, j], grade: (b.grade.sets[i] || a.grade.sets[i] || {}).name, mass: (b.mass.sets[j] || a.mass.sets[j] || {}).name,
          old: ra[j] ?? null, new: rb[j] ?? null });
      }
    }
  }
  if (a.output_resolution !== b.output_resolution) out.resolution = { old: a.output_resolution, new: b.output_resolution };
  return out;
}
