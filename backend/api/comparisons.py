"""``GET /api/comparisons``: several runs on a common time base, metrics side by side, shift events."""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from fastapi import APIRouter, Query

from backend.api.deps import SessionDep
from backend.api.simulations import load_run, parse_columns
from backend.services.errors import InvalidRequest
from backend.services.runner import run_info
from backend.services.schemas import MAX_COMPARE_RUNS, Comparison
from calib_store.runs import decode_trace, get_trace_blob, trace_columns

router = APIRouter(prefix="/comparisons", tags=["comparisons"])

DEFAULT_COLUMNS = [
    "speed_kmh",
    "target_speed_kmh",
    "gear",
    "target_gear",
    "pedal_pct",
    "brake_pct",
    "motor_torque_nm",
    "motor_speed_rpm",
    "grade_sin",
    "mass_kg",
    "mass_est_kg",
    "grade_sin_est",
    "mass_est_valid",
    "grade_sin_est_valid",
    "grade_sin_est_std",
    "mass_est_std_kg",
    "shift_offset_kmh",
    "upshift_point_kmh",
    "lever_push_mm",
    "lever_select_mm",
]
MAX_POINTS = 200_000


def _parse_runs(runs: str) -> list[int]:
    ids: list[int] = []
    for part in runs.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            rid = int(part)
        except ValueError:
            raise InvalidRequest(f"runs: {part!r} is not a run id (expected e.g. runs=1,2)") from None
        if rid < 1 or rid > 2**63 - 1:
            raise InvalidRequest(f"runs: {rid} is not a valid run id")
        if rid not in ids:
            ids.append(rid)
    if not ids:
        raise InvalidRequest("runs: give at least one run id, e.g. runs=1,2")
    if len(ids) > MAX_COMPARE_RUNS:
        raise InvalidRequest(f"runs: at most {MAX_COMPARE_RUNS} runs can be compared, got {len(ids)}")
    return ids


def _resample(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation for continuous signals, previous-sample hold for integer ones (gears)."""
    if np.issubdtype(values.dtype, np.integer) or values.dtype == np.bool_:
        idx = np.clip(np.searchsorted(t_src, t + 1e-9, side="right") - 1, 0, len(t_src) - 1)
        return values[idx].astype(np.float64)
    return np.interp(t, t_src, values.astype(np.float64))


def _as_list(a: np.ndarray) -> list[float | None]:
    a32 = a.astype(np.float32)
    finite = np.isfinite(a32)
    strs = a32.astype(str)
    return [float(s) if ok else None for s, ok in zip(strs.tolist(), finite.tolist(), strict=True)]


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


@router.get(
    "",
    operation_id="compare_runs",
    response_model=Comparison,
    summary="Compare runs on a common time base",
    responses={404: {"description": "unknown run"}, 422: {"description": "bad run list, column or step"}},
)
def compare_runs(
    session: SessionDep,
    runs: Annotated[str, Query(max_length=200, description="comma-separated run ids", examples=["1,2"])],
    columns: Annotated[
        str | None,
        Query(max_length=2000, description="columns to resample (default: the main signals present in the runs)"),
    ] = None,
    dt_s: Annotated[
        float | None,
        Query(
            ge=0.001, le=60.0, description="step of the common time base, s (default: the coarsest step of the runs)"
        ),
    ] = None,
):
    """The runs' traces resampled onto one time base (the overlap of their time spans, at the coarsest
    step), their summary metrics side by side with differences to the first run, and their shifts."""
    ids = _parse_runs(runs)
    wanted = parse_columns(columns)
    infos, blobs = [], []
    for rid in ids:
        infos.append(run_info(load_run(session, rid)))
        blobs.append(get_trace_blob(session, rid))
    available = [set(trace_columns(b)) for b in blobs]
    if wanted is None:
        union = set().union(*available)
        wanted = [c for c in DEFAULT_COLUMNS if c in union]
    else:
        unknown = [c for c in wanted if not any(c in a for a in available)]
        if unknown:
            raise InvalidRequest(f"columns: no run has column(s) {unknown}")
        wanted = [c for c in dict.fromkeys(wanted) if c != "t_s"]

    traces = [decode_trace(b, ["t_s"] + [c for c in wanted if c in a]) for b, a in zip(blobs, available, strict=True)]
    t_starts = [float(tr["t_s"][0]) for tr in traces if tr["t_s"].size]
    t_ends = [float(tr["t_s"][-1]) for tr in traces if tr["t_s"].size]
    if len(t_starts) != len(traces):
        raise InvalidRequest("runs: a run has an empty trace")
    steps = [float(np.median(np.diff(tr["t_s"]))) if tr["t_s"].size > 1 else 0.01 for tr in traces]
    step = dt_s if dt_s is not None else max(steps)
    t0, t1 = max(t_starts), min(t_ends)
    if t1 < t0:
        raise InvalidRequest("runs: the runs' time spans do not overlap")
    n = int(math.floor((t1 - t0) / step + 1e-9)) + 1
    if n * max(1, len(wanted)) * len(traces) > MAX_POINTS * 10 or n > MAX_POINTS:
        raise InvalidRequest(f"dt_s: {n} points on the common time base is too many; use a larger dt_s")
    t = t0 + step * np.arange(n)

    out_traces: dict[str, dict[str, list[float | None]]] = {}
    for info, tr in zip(infos, traces, strict=True):
        cols: dict[str, list[float | None]] = {}
        for c in wanted:
            if c in tr:
                cols[c] = _as_list(_resample(tr["t_s"], tr[c], t))
            else:
                cols[c] = [None] * n
        out_traces[str(info.id)] = cols

    metric_names: list[str] = []
    for info in infos:
        for k in info.summary.get("metrics", {}):
            if k not in metric_names:
                metric_names.append(k)
    metrics = []
    for m in metric_names:
        values = {str(i.id): i.summary.get("metrics", {}).get(m) for i in infos}
        first = values[str(infos[0].id)]
        diff = {rid: (v - first if _is_number(v) and _is_number(first) else None) for rid, v in values.items()}
        metrics.append({"metric": m, "values": values, "diff": diff})

    return {
        "runs": infos,
        "t_s": [float(v) for v in np.round(t, 9)],
        "traces": out_traces,
        "metrics": metrics,
        "shifts": {str(i.id): i.summary.get("shifts", []) for i in infos},
    }
