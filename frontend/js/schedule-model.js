// The shift schedule as one object: the four lines over the pedal, their pairs and the rules they obey.
// Pure (no DOM), unit-tested with node --test. The server applies the same order rules on save
// (calib_store/validation.py SHIFT_ORDER); here they are checked while editing.

export const LINES = [
  { name: 'SHFT_Up12_kmh', label: '1→2 up', gear: 1, dir: 'up' },
  { name: 'SHFT_Dn21_kmh', label: '2→1 down', gear: 1, dir: 'down' },
  { name: 'SHFT_Up23_kmh', label: '2→3 up', gear: 2, dir: 'up' },
  { name: 'SHFT_Dn32_kmh', label: '3→2 down', gear: 2, dir: 'down' },
];

/** (lower, upper, rule): the lower line must lie strictly below the upper one at every pedal point. */
export const ORDER = [
  ['SHFT_Dn21_kmh', 'SHFT_Up12_kmh', 'the 2→1 downshift line must lie below the 1→2 upshift line'],
  ['SHFT_Dn32_kmh', 'SHFT_Up23_kmh', 'the 3→2 downshift line must lie below the 2→3 upshift line'],
  ['SHFT_Up12_kmh', 'SHFT_Up23_kmh', 'the 1→2 upshift line must lie below the 2→3 upshift line'],
];

/** Hysteresis pairs (down, up, label). */
export const PAIRS = [
  ['SHFT_Dn21_kmh', 'SHFT_Up12_kmh', '1↔2'],
  ['SHFT_Dn32_kmh', 'SHFT_Up23_kmh', '2↔3'],
];

export const MIN_HYSTERESIS = 'ADP_MinHysteresis_kmh';

/** numpy.interp: linear between breakpoints, held beyond the ends. */
export function interp(xs, ys, x) {
  const n = xs.length;
  if (!n) return NaN;
  if (x <= xs[0]) return ys[0];
  if (x >= xs[n - 1]) return ys[n - 1];
  let i = 1;
  while (i < n && xs[i] < x) i += 1;
  const x0 = xs[i - 1]; const x1 = xs[i];
  return x1 === x0 ? ys[i] : ys[i - 1] + ((ys[i] - ys[i - 1]) * (x - x0)) / (x1 - x0);
}

/** True when `params` hold all four lines as curves. */
export function hasSchedule(params) {
  return LINES.every((l) => params[l.name] && params[l.name].kind === 'curve');
}

const fmt = (v) => String(Number(Number(v).toPrecision(6)));

/**
 * Problems of the schedule: [{parameter, cell: [i], kind: 'order'|'hysteresis', message}].
 * 'order' is what the server rejects; 'hysteresis' flags a band narrower than `minHysteresisKmh`
 * (the adaptive strategy never moves a downshift line closer than that to its upshift line).
 */
export function checkSchedule(params, minHysteresisKmh = null) {
  const out = [];
  for (const [lo, up, rule] of ORDER) {
    const L = params[lo]; const U = params[up];
    if (!L || !U) continue;
    L.x.forEach((px, i) => {
      const u = interp(U.x, U.values, px);
      if (!(L.values[i] < u)) {
        out.push({ parameter: lo, cell: [i], kind: 'order',
          message: `${rule}: at pedal ${fmt(px)} % ${lo} = ${fmt(L.values[i])} is not below ${up} = ${fmt(u)}` });
      }
    });
    const lx = new Set(L.x);
    U.x.forEach((px, j) => {
      if (lx.has(px)) return;
      const l = interp(L.x, L.values, px);
      if (!(l < U.values[j])) {
        out.push({ parameter: up, cell: [j], kind: 'order',
          message: `${rule}: at pedal ${fmt(px)} % ${up} = ${fmt(U.values[j])} is not above ${lo} = ${fmt(l)}` });
      }
    });
  }
  if (Number.isFinite(minHysteresisKmh) && minHysteresisKmh > 0) {
    for (const [dn, up, label] of PAIRS) {
      const D = params[dn]; const U = params[up];
      if (!D || !U) continue;
      D.x.forEach((px, i) => {
        const h = interp(U.x, U.values, px) - D.values[i];
        if (h >= 0 && h < minHysteresisKmh) {
          out.push({ parameter: dn, cell: [i], kind: 'hysteresis',
            message: `hysteresis ${label} at pedal ${fmt(px)} % is ${fmt(h)} km/h, below ${MIN_HYSTERESIS} = ${fmt(minHysteresisKmh)} km/h` });
        }
      });
    }
  }
  return out;
}

/**
 * The schedule as one table: a row per pedal breakpoint of any line (sorted), with each line's value where
 * that line has the breakpoint (else null) and the hysteresis of each pair (interpolated).
 */
export function scheduleTable(params) {
  const xs = [...new Set(LINES.flatMap((l) => params[l.name].x))].sort((a, b) => a - b);
  return xs.map((px) => {
    const row = { pedal: px, values: {}, index: {}, hysteresis: {} };
    for (const l of LINES) {
      const p = params[l.name];
      const i = p.x.indexOf(px);
      row.values[l.name] = i >= 0 ? p.values[i] : null;
      row.index[l.name] = i >= 0 ? i : null;
    }
    for (const [dn, up, label] of PAIRS) {
      row.hysteresis[label] = interp(params[up].x, params[up].values, px) - interp(params[dn].x, params[dn].values, px);
    }
    return row;
  });
}

/** Polygon of a hysteresis band: down line left→right, then up line right→left (for a filled plot). */
export function bandPolygon(params, dn, up) {
  const xs = [...new Set([...params[dn].x, ...params[up].x])].sort((a, b) => a - b);
  const lower = xs.map((x) => interp(params[dn].x, params[dn].values, x));
  const upper = xs.map((x) => interp(params[up].x, params[up].values, x));
  return { x: [...xs, ...[...xs].reverse()], y: [...lower, ...upper.reverse()] };
}
