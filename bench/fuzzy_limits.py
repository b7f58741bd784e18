"""Compile time of the fuzzy offset map at the schema's limits (issue 12: a bounded system compiles in a
stated time).

Prints the time to compile ``FZY_OffsetMap`` for the paper's system (the reference, measured in the same
run) and for evenly spread systems of 3 … ``MAX_FUZZY_INPUT_SETS`` sets per input, with the ratio to the
reference.  The largest allowed system is what an edit may make the server compute (outside any database
transaction)::

    python bench/fuzzy_limits.py [--smoke]

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): the reference and 3 sets per input only.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hostile_probe import fuzzy_system  # noqa: E402

from calib_store.model import FuzzySystem  # noqa: E402
from calib_store.validation import MAX_FUZZY_INPUT_SETS  # noqa: E402


def _time(fs: FuzzySystem) -> tuple[float, tuple[int, int]]:
    from backend.tcu.fuzzy import compile_offset_map

    t0 = time.perf_counter()
    m, g, _ = compile_offset_map(fs)
    return (time.perf_counter() - t0) * 1e3, (len(m), len(g))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: 3 sets per input only")
    args = ap.parse_args()
    from backend.tcu.fuzzy import default_fuzzy_system

    _time(default_fuzzy_system())  # load the compiled kernels first
    ref_ms, ref_grid = _time(default_fuzzy_system())
    print(f"paper system (reference): {ref_ms:8.0f} ms, map {ref_grid[0]} x {ref_grid[1]}")
    for n in [3] if args.smoke else sorted({3, 5, 8, MAX_FUZZY_INPUT_SETS}):
        ms, grid = _time(FuzzySystem.model_validate(fuzzy_system(n)))
        print(f"{n:2d} sets per input:       {ms:8.0f} ms, map {grid[0]} x {grid[1]}, {ms / ref_ms:5.1f} x reference")


if __name__ == "__main__":
    main()
