"""Which traces of the built-in scenarios differ from another revision's, column by column.

A change meant to leave the simulation as it was (a refactor, a new feature that must not touch the
paper's scenarios) is checked with it: every built-in scenario over time, both strategies, seed 0, is run
here and at ``--against REV`` (exported with ``git archive``, run in a subprocess with its own numba
cache), and the columns that are not byte-identical are listed. It was the merge check of roads over
distance (the traces of the time scenarios were byte-identical to the revision before).

    python bench/trace_identity.py --against REV [--columns speed_kmh,gear,...] [--scenarios hill-10deg,...]

Exit status 1 when something differs. Timing: about 1–2 min (the reference compiles its kernel).

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): ``hill-10deg`` only, against ``HEAD`` unless
``--against`` is given; what differs is listed but not judged (exit status 0: the smoke run checks the
bench, not the tree). The reference still compiles its kernel (about a minute of CPU). Without git or
outside a git checkout it prints ``skipped: ...`` and exits 0.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import textwrap
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
_DUMP = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from backend.sim import simulate
    ids = json.loads(sys.argv[2])
    out = {}
    for sid in ids:
        for strategy in ("baseline", "adaptive"):
            for k, v in simulate(sid, strategy=strategy, seed=0).trace.items():
                out[f"{sid}|{strategy}|{k}"] = np.asarray(v)
    np.savez(sys.argv[1], **out)
    """
)


def _git(*args, **kw):
    return subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, timeout=120, **kw)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", metavar="REV", help="git revision to compare with (required but with --smoke)")
    ap.add_argument("--columns", default="", help="comma-separated trace columns to compare (default: all)")
    ap.add_argument("--scenarios", default="", help="comma-separated scenario ids (default: every one over time)")
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: hill-10deg against HEAD, not judged")
    args = ap.parse_args()
    if args.smoke:
        args.against = args.against or "HEAD"
        args.scenarios = args.scenarios or "hill-10deg"
    elif not args.against:
        ap.error("--against REV is required")
    from backend.sim import list_scenarios, simulate

    if shutil.which("git") is None or _git("rev-parse", "--git-dir").returncode != 0:
        why = "git is not installed" if shutil.which("git") is None else f"{REPO} is not a git checkout"
        if args.smoke:
            print(f"skipped: {why}; trace_identity compares with a git revision")
            return 0
        print(f"trace_identity: {why}", file=sys.stderr)
        return 2
    rev = _git("rev-parse", "--verify", "--quiet", f"{args.against}^{{commit}}", text=True)
    if rev.returncode != 0:
        print(f"trace_identity: revision {args.against!r} not found", file=sys.stderr)
        return 2
    ids = [s.id for s in list_scenarios() if getattr(s, "grade_over_distance", None) is None]
    if args.scenarios:
        wanted = [x for x in args.scenarios.split(",") if x]
        unknown = sorted(set(wanted) - set(ids))
        if unknown:
            print(f"trace_identity: no such scenario over time: {', '.join(unknown)}", file=sys.stderr)
            return 2
        ids = wanted
    cols = [c for c in args.columns.split(",") if c]
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        (tmp / "tree.tar").write_bytes(_git("archive", rev.stdout.strip(), check=True).stdout)
        with tarfile.open(tmp / "tree.tar") as tar:
            tar.extractall(tmp / "tree", filter="data")
        (tmp / "dump.py").write_text(_DUMP)
        env = dict(os.environ, PYTHONPATH=str(tmp / "tree"), NUMBA_CACHE_DIR=str(tmp / "numba"))
        out = tmp / "ref.npz"
        subprocess.run(
            [sys.executable, str(tmp / "dump.py"), str(out), json.dumps(ids)],
            cwd=tmp / "tree",
            env=env,
            check=True,
            timeout=1800,
        )
        ref = np.load(out)
        differ, missing = [], []
        for sid in ids:
            for strategy in ("baseline", "adaptive"):
                tr = simulate(sid, strategy=strategy, seed=0).trace
                for col, v in tr.items():
                    if cols and col not in cols:
                        continue
                    key = f"{sid}|{strategy}|{col}"
                    if key not in ref.files:
                        missing.append(key)
                    elif np.asarray(v).tobytes() != ref[key].tobytes():
                        differ.append(key)
    print(
        f"{len(ids)} scenarios × 2 strategies against {args.against}: {len(differ)} columns differ, {len(missing)} new"
    )
    for key in differ:
        print("  differs:", key)
    for key in missing:
        print("  new:", key)
    if args.smoke:
        print("differences not judged at the smoke size")
        return 0
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
