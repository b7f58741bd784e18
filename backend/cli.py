"""``shiftcal`` command line: simulate, serve, sweep, autocal, delay, user, db."""

from __future__ import annotations

import argparse
import json
import sys


def _cmd_simulate(args: argparse.Namespace) -> int:
    from backend.sim import simulate
    from backend.sim.scenarios import get_scenario

    try:
        scenario = _scenario_file(args.scenario_file) if args.scenario_file else get_scenario(args.scenario)
        if args.grade_over_distance:
            x_m, g = _parse_points(args.grade_over_distance, "--grade-over-distance", "X_M")
            scenario = scenario.with_grade_over_distance(x_m, g)
        elif args.grade_over_time:
            t_s, g = _parse_points(args.grade_over_time, "--grade-over-time", "T_S")
            scenario = scenario.with_grade_over_time(t_s, g)
        if args.load_change:
            scenario = scenario.with_load_changes(_parse_load_changes(args.load_change))
        result = simulate(
            scenario, strategy=args.strategy, mass_kg=args.mass_kg, seed=args.seed, noise=not args.no_noise
        )
    except (KeyError, ValueError, NotImplementedError) as exc:
        msg = exc.args[0] if exc.args else str(exc)
        print(f"shiftcal simulate: {msg}", file=sys.stderr)
        return 2
    if args.trace:
        result.to_csv(args.trace)
    if args.json:
        print(json.dumps(result.summary))
    else:
        s = result.summary
        m = s["metrics"]
        print(
            f"{s['scenario']}  strategy={s['strategy']}  mass={s['mass_kg']:.0f} kg  "
            f"{s['duration_s']:g} s @ {s['dt_s'] * 1000:g} ms"
        )
        for sh in s["shifts"]:
            print(f"  {sh['t_s']:7.2f} s  {sh['from_gear']}→{sh['to_gear']}  at {sh['speed_kmh']:6.2f} km/h")
        for key in (
            "shift_count",
            "hunting_count",
            "min_speed_kmh",
            "final_speed_kmh",
            "distance_m",
            "energy_traction_kwh",
            "energy_regen_kwh",
            "battery_energy_kwh",
            "kwh_per_100km",
            "regen_recovered_kwh",
            "soc_end",
            "overspeed_s",
        ):
            print(f"  {key:<20} {m.get(key)}")
        if args.trace:
            print(f"  trace written to {args.trace}")
    return 0


def _parse_points(text: str, option: str, axis: str) -> tuple[list[float], list[float]]:
    """``"0:0,15:0,25:0.06"`` → ``([0, 15, 25], [0, 0, 0.06])``; ``ValueError`` naming the bad point."""
    xs, gs = [], []
    for i, item in enumerate(p for p in text.split(",") if p.strip()):
        a, sep, b = item.partition(":")
        try:
            if not sep:
                raise ValueError
            xs.append(float(a))
            gs.append(float(b))
        except ValueError:
            raise ValueError(f"{option} point {i} {item.strip()!r}: expected {axis}:SIN_A, e.g. 15:0.06") from None
    if not xs:
        raise ValueError(f"{option}: needs at least one {axis}:SIN_A point")
    return xs, gs


def _scenario_file(path: str):
    """The inline custom scenario of the JSON file ``path`` (the body of ``POST /api/simulations``'s
    ``scenario``), validated as the API validates it; ``ValueError`` naming the field."""
    from pydantic import ValidationError

    from backend.services.errors import InvalidRequest
    from backend.services.scenarios import build_custom
    from backend.services.schemas import CustomScenario

    try:
        with open(path, encoding="utf-8") as fh:
            body = CustomScenario.model_validate_json(fh.read())
        return build_custom(body)
    except OSError as exc:
        raise ValueError(f"--scenario-file {path}: {exc.strerror or exc}") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err.get("loc", ())) or "scenario"
        raise ValueError(f"--scenario-file {path}: {where}: {err.get('msg', '')}") from None
    except InvalidRequest as exc:
        raise ValueError(f"--scenario-file {path}: {exc.message}") from None


def _parse_load_changes(items: list[str]) -> list[tuple[float, float]]:
    """``["37:8000", ...]`` → ``[(37.0, 8000.0), ...]``; ``ValueError`` naming the bad item."""
    out = []
    for item in items:
        t, sep, m = item.partition(":")
        try:
            if not sep:
                raise ValueError
            out.append((float(t), float(m)))
        except ValueError:
            raise ValueError(f"--load-change {item!r}: expected T_S:MASS_KG, e.g. 37:8000") from None
    return out


def _read_trace_csv(path: str) -> dict:
    import numpy as np

    with open(path, encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.shape[1] != len(header):
        raise ValueError(f"{path}: {len(header)} header columns but {data.shape[1]} data columns")
    return {name: data[:, i] for i, name in enumerate(header)}


def _cmd_delay(args: argparse.Namespace) -> int:
    from backend.tcu.delay_ident import identify_torque_delay
    from backend.tcu.measurement import measurements_from_trace

    try:
        logs = []
        for path in args.trace:
            tr = _read_trace_csv(path)
            missing = [
                c
                for c in ("speed_meas_kmh", "torque_meas_nm", "gear", "shift_phase", "pedal_pct", "brake_pct")
                if c not in tr
            ]
            if missing:
                raise ValueError(f"{path}: missing columns {', '.join(missing)}")
            logs.append(measurements_from_trace(tr))
        res = identify_torque_delay(logs)
    except (OSError, ValueError) as exc:
        print(f"shiftcal delay: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(res.as_dict()))
    else:
        print(
            f"torque-signal delay: {res.delay_s * 1000:.1f} ms ± {res.delay_std_s * 1000:.1f} ms (1σ; calibrated: "
            f"{res.calibrated_delay_s * 1000:.0f} ms ± {res.calibrated_delay_std_s * 1000:.0f} ms)"
        )
        print("  per log: " + ", ".join(f"{d * 1000:.1f} ms" for d in res.per_log_delay_s))
        print("  grid search (10 ms):")
        for d, c in res.cost_by_delay.items():
            print(f"  {d * 1000:5.0f} ms  learnt speed noise² {c:.6f} (km/h)²{'  <-' if d == res.grid_delay_s else ''}")
        if res.nll_by_delay:
            print("  fine stage (1 ms): −2 ln L above its minimum")
            for d, c in res.nll_by_delay.items():
                print(f"  {d * 1000:5.0f} ms  {c:8.1f}")
        if not args.save:
            print("  set MEST_TorqueDelay_s and MEST_TorqueDelayStd_s to these in the calibration (or --save NAME)")
    if args.save:
        from backend.services.autocal import save_changes

        try:
            info = save_changes(
                res.changes(),
                args.save,
                message=res.message(),
                database_url=args.db,
                author=args.author,
                base_version=args.base_version,
            )
        except Exception as exc:  # store errors (unknown calibration, conflict, validation) carry their messages
            print(f"shiftcal delay: could not save: {exc}", file=sys.stderr)
            return 1
        print(
            f"  saved as {args.save} version {getattr(info, 'number', info)}",
            file=sys.stderr if args.json else sys.stdout,
        )
    return 0


def _cmd_serve(args: argparse.Namespace) -> int:
    from backend.main import serve

    serve(host=args.host, port=args.port)
    return 0


def _cmd_user(args: argparse.Namespace) -> int:
    from backend.services.usercli import run

    return run(args)


def _cmd_db(args: argparse.Namespace) -> int:
    from backend.services.dbcli import run

    return run(args)


def _delegate(module: str, argv: list[str]) -> int:
    import importlib

    return int(importlib.import_module(module).cli_main(argv))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``shiftcal``."""
    p = argparse.ArgumentParser(prog="shiftcal", description="Shift-strategy calibration for 3-speed AMT e-trucks")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="run a scenario with the TCU in the loop")
    which = s.add_mutually_exclusive_group(required=True)
    which.add_argument(
        "--scenario",
        help="scenario id: hill-10deg, throttle-ramp, estimator-hill, downhill-40kmh, depot-ramp, "
        "vecto-urban-delivery, vecto-regional-delivery, ...",
    )
    which.add_argument(
        "--scenario-file",
        metavar="FILE.json",
        help="a custom scenario as JSON, the 'scenario' object of POST /api/simulations "
        '(e.g. {"duration_s": 60, "mass_kg": 22000, "grade_over_distance": {"x_m": [0, 15, 25], '
        '"grade_sin": [0, 0, 0.06]}, "target_speed": {"t_s": [0, 2, 14], "speed_kmh": [0, 0, 20]}})',
    )
    road = s.add_mutually_exclusive_group()
    road.add_argument(
        "--grade-over-distance",
        metavar="X_M:SIN_A,...",
        help="replace the scenario's gradient by a road over distance: sin α at metres from the start, "
        "linear between, held beyond the ends (e.g. 0:0,15:0,25:0.06 — a ramp to 6 %% from 15 m to 25 m)",
    )
    road.add_argument(
        "--grade-over-time",
        metavar="T_S:SIN_A,...",
        help="replace the scenario's gradient by one over time: sin α at seconds (the paper's convention)",
    )
    s.add_argument("--mass-kg", type=float, default=None, help="vehicle mass, kg (default: the scenario's)")
    s.add_argument("--strategy", choices=("baseline", "adaptive"), default="baseline")
    s.add_argument("--seed", type=int, default=0, help="sensor-noise seed")
    s.add_argument("--no-noise", action="store_true", help="ideal sensors")
    s.add_argument(
        "--load-change",
        action="append",
        metavar="T_S:MASS_KG",
        default=[],
        help="from T_S on the truck weighs MASS_KG (loading/unloading at a stop; repeatable)",
    )
    s.add_argument("--trace", metavar="FILE.csv", help="write the trace as CSV")
    s.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    s.set_defaults(func=_cmd_simulate)

    d = sub.add_parser("delay", help="identify the torque-signal network delay from recorded traces (CSV)")
    d.add_argument(
        "--trace",
        action="append",
        required=True,
        metavar="FILE.csv",
        help="a trace as 'shiftcal simulate --trace' writes it (repeatable; drives with launches and shifts)",
    )
    d.add_argument("--json", action="store_true", help="print the result as one JSON object")
    d.add_argument(
        "--save",
        metavar="NAME",
        help="store the delay and its 1σ (MEST_TorqueDelay_s, MEST_TorqueDelayStd_s) as a new version of NAME",
    )
    d.add_argument("--db", default=None, help="database URL (default: SHIFTCAL_DATABASE_URL / settings)")
    d.add_argument("--base-version", type=int, default=None, help="base version (default: head)")
    d.add_argument("--author", default="delay-ident")
    d.set_defaults(func=_cmd_delay)

    v = sub.add_parser("serve", help="start the dashboard and REST API")
    v.add_argument("--host", default="127.0.0.1")
    v.add_argument("--port", type=int, default=8000)
    v.set_defaults(func=_cmd_serve)

    u = sub.add_parser("user", help="manage accounts: add, passwd, token, list, set")
    usub = u.add_subparsers(dest="user_command", required=True)
    ua = usub.add_parser("add", help="create an account")
    ua.add_argument("name")
    ua.add_argument("--role", choices=("viewer", "engineer", "releaser", "admin"), default="viewer")
    ua.add_argument("--display-name", default="")
    ua.add_argument(
        "--password-stdin",
        action="store_true",
        help="read the password from standard input (default: ask twice on a terminal, else generate one and print it)",
    )
    up = usub.add_parser("passwd", help="set an account's password (ends its browser sessions)")
    up.add_argument("name")
    up.add_argument("--password-stdin", action="store_true")
    ut = usub.add_parser("token", help="create a personal API token and print it (only once)")
    ut.add_argument("name")
    ut.add_argument(
        "--scope",
        choices=("viewer", "engineer", "releaser", "admin"),
        default=None,
        help="role cap of the token (default: the account's role)",
    )
    ut.add_argument("--days", type=int, default=90, help="lifetime in days")
    ut.add_argument("--label", default="", help="what the token is for, e.g. CI")
    usub.add_parser("list", help="list the accounts")
    us = usub.add_parser("set", help="change an account's role or disable/enable it")
    us.add_argument("name")
    us.add_argument("--role", choices=("viewer", "engineer", "releaser", "admin"))
    us.add_argument("--disable", action="store_true")
    us.add_argument("--enable", action="store_true")
    u.set_defaults(func=_cmd_user)

    db = sub.add_parser("db", help="the database's schema: upgrade it, or show its revision")
    dbsub = db.add_subparsers(dest="db_command", required=True)
    url_help = "database URL (default: SHIFTCAL_DATABASE_URL / settings)"
    dbu = dbsub.add_parser(
        "upgrade", help="apply the missing schema revisions (the server also does this at every start)"
    )
    dbu.add_argument("--database-url", default=None, help=url_help)
    dbu.add_argument("--to", default="head", metavar="REVISION", help="stop at this revision (default: head)")
    dbc = dbsub.add_parser("current", help="print the database's schema revision (changes nothing)")
    dbc.add_argument("--database-url", default=None, help=url_help)
    dbc.add_argument("--check", action="store_true", help="exit status 1 when the database is not at the head")
    db.set_defaults(func=_cmd_db)

    sub.add_parser("sweep", help="mass × peak-gradient robustness sweep (see 'shiftcal sweep -h')", add_help=False)
    sub.add_parser("autocal", help="auto-calibrate the gradient tables (see 'shiftcal autocal -h')", add_help=False)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``shiftcal`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "sweep":
        return _delegate("backend.sim.sweep", argv[1:])
    if argv and argv[0] == "autocal":
        return _delegate("backend.services.autocal", argv[1:])
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
