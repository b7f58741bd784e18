// Engineering units offered for display and entry. The stored value keeps its unit (the gradient is stored as
// sin α, as the TCU uses it); these are views of it.

const RAD = Math.PI / 180;

/** Gradient units: stored sin α shown as sin α, % (100·tan α) or degrees. */
export const GRADE_UNITS = {
  sin: { id: 'sin', label: 'sin α', to: (s) => s, from: (v) => v },
  pct: { id: 'pct', label: '%', to: (s) => Math.tan(Math.asin(s)) * 100, from: (p) => Math.sin(Math.atan(p / 100)) },
  deg: { id: 'deg', label: '°', to: (s) => Math.asin(s) / RAD, from: (d) => Math.sin(d * RAD) },
};

/** True for a unit string that is a plain gradient in sin α ("sin", "sin α"), not a rate ("sin/s"). */
export function isGradeUnit(unit) {
  return /^sin( ?α)?$/i.test(String(unit || '').trim());
}

/**
 * The display conversions of a parameter for a chosen gradient unit id: {v?, x?, y?} each {to, from, label},
 * only for the parts (values, x axis, y axis) whose unit is a gradient. Empty when the unit is sin α.
 */
export function gradeConversions(p, unitId) {
  const u = GRADE_UNITS[unitId];
  if (!u || unitId === 'sin') return {};
  const out = {};
  if (isGradeUnit(p.unit)) out.v = u;
  if (isGradeUnit(p.unit_x)) out.x = u;
  if (isGradeUnit(p.unit_y)) out.y = u;
  return out;
}

/** Whether a parameter has any part in sin α (values or axes). */
export function hasGrade(p) {
  return isGradeUnit(p.unit) || isGradeUnit(p.unit_x) || isGradeUnit(p.unit_y);
}
