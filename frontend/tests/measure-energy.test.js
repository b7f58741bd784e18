// Labels, units and better direction of the energy metrics (frontend/js/measure.js), node --test frontend/tests.
import test from 'node:test';
import assert from 'node:assert/strict';
import { metricInfo } from '../js/measure.js';

test('energy per distance: its own unit, lower is better', () => {
  assert.deepEqual(metricInfo('kwh_per_100km'), { label: 'Energy per 100 km', unit: 'kWh/100 km', better: 'lower' });
  assert.deepEqual(metricInfo('kwh_per_tkm'), { label: 'Energy per t·km', unit: 'kWh/(t·km)', better: 'lower' });
  assert.deepEqual(metricInfo('battery_energy_kwh'), { label: 'Battery energy', unit: 'kWh', better: 'lower' });
});

test('the other units are unchanged by the energy rules', () => {
  assert.equal(metricInfo('energy_kwh').unit, 'kWh');
  assert.equal(metricInfo('regen_recovered_kwh').unit, 'kWh');
  assert.equal(metricInfo('min_hill_speed_kmh').unit, 'km/h');
});
