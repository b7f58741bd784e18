"""The transmission control unit: shift schedule, estimators, fuzzy shift-point offset, calibration.

Plain typed functions (numba-compiled where they run every 10 ms step); no FastAPI, no database.
"""
