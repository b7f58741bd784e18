"""The truck as both the plant and the controller know it: the neutral package of the numeric core.

``backend.sim`` (the plant and the loop) and ``backend.tcu`` (the controller) both import from here, and this
package imports neither, so the two depend one way only (the loop calls the TCU):

- ``vehicle``: Table 1 parameters (``VehicleParams``, ``PAPER_VEHICLE``, the unloaded and loaded masses) and the
  forces of Eq. 1 with the rotating masses (compiled);
- ``motor``: the drive motor's torque/speed envelope and rotor inertia (``MotorParams``, ``PAPER_MOTOR``);
- ``efficiency``: the motor and inverter loss model, its efficiency maps and the compiled loss lookup;
- ``sensors``: noise, resolution and delay of the TCU's inputs (``SensorParams``, ``DEFAULT_SENSORS``);
- ``lookup``: the compiled table lookups (bracket, clamped linear interpolation) every map is read with.
"""
