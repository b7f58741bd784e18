// Unit tests of the measurement helpers (metric labels, better/worse, signal units, fixed run colours).
import test from 'node:test';
import assert from 'node:assert/strict';
import { metricInfo, betterOrWorse, signalUnit, runColors } from '../js/measure.js';

class MemoryStore { constructor() { this.m = new Map(); } getItem(k) { return this.m.has(k) ? this.m.get(k) : null; } setItem(k, v) { this.m.set(k, String(v)); } }

test('metrics carry readable labels and units', () => {
  assert.deepEqual(metricInfo('min_speed_kmh'), { label: 'Minimum speed', unit: 'km/h', better: 'higher' });
  assert.equal(metricInfo('energy_kwh').unit, 'kWh');
  assert.equal(metricInfo('mass_convergence_time_s').unit, 's');
  const tig = metricInfo('time_in_gear_s.2');
  assert.equal(tig.label, 'Time in gear 2');
  assert.equal(tig.unit, 's');
  assert.equal(tig.better, null);
});

test('better/worse follows the metric direction, none where undefined', () => {
  assert.equal(betterOrWorse('hunting_count', -2), 'better');
  assert.equal(betterOrWorse('hunting_count', 1), 'worse');
  assert.equal(betterOrWorse('min_hill_speed_kmh', 3), 'better');
  assert.equal(betterOrWorse('min_hill_speed_kmh', -3), 'worse');
  assert.equal(betterOrWorse('grade_error_model_rms_sin', -0.01), 'better');
  assert.equal(betterOrWorse('time_in_gear_s.1', 5), null);
  assert.equal(betterOrWorse('shift_count', 0), null);
});

test('signal units from the name suffix', () => {
  assert.equal(signalUnit('motor_torque_nm'), 'N·m');
  assert.equal(signalUnit('grade_sin_est'), '');
  assert.equal(signalUnit('grade_sin'), 'sin α');
  assert.equal(signalUnit('valve_current_ma'), 'mA');
  assert.equal(signalUnit('t_s'), 's');
});

test('a run keeps its colour whatever the selection and order', () => {
  const store = new MemoryStore();
  const pal = ['a', 'b', 'c'];
  const first = runColors([7, 3], pal, store);
  const again = runColors([3, 9, 7], pal, store);
  assert.equal(again.get('7'), first.get('7'));
  assert.equal(again.get('3'), first.get('3'));
  assert.notEqual(again.get('9'), again.get('7'));
  assert.notEqual(again.get('9'), again.get('3'));
  assert.equal(runColors([9], pal, store).get('9'), again.get('9'));
});
