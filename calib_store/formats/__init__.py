"""File formats of calibration datasets: DCM 2.0, CDFX (ASAM CDF 2.0), CSV, JSON, C header.

Writers take a dataset plus :class:`ExportContext` (calibration name, version, history); readers return a
:class:`ParsedFile` (parameters, fuzzy system, what was skipped and why).
"""
