"""Versions: immutability, conflicts, release, diff, history, rollback, seeding (schema upgrades: test_migrations)."""

from __future__ import annotations

import sqlite3
import threading

import pytest
from sqlmodel import Session
from store_fixtures import peak_offset_map, small_dataset

from calib_store.store import (
    AlreadyExists,
    Conflict,
    Frozen,
    NotFound,
    compare_with_reference,
    create_calibration,
    create_version,
    delete_calibration,
    delete_version,
    diff_datasets,
    diff_versions,
    get_calibration,
    get_version,
    init_db,
    list_calibrations,
    list_versions,
    make_engine,
    parameter_history,
    release_version,
    rollback_version,
    seed_if_empty,
)

try:  # the triggers' errors as the driver raises them: sqlite3, or psycopg on PostgreSQL
    import psycopg

    DB_ERRORS: tuple[type[Exception], ...] = (sqlite3.DatabaseError, psycopg.Error)
except ImportError:  # pragma: no cover - psycopg is a test dependency
    DB_ERRORS = (sqlite3.DatabaseError,)


def test_create_version_records_parent_author_hash(store, dataset):
    v2 = create_version(
        store,
        "cal",
        base_version=1,
        author="bob",
        message="heavier base mass",
        changes={"VEH_Mass0_kg": {"values": 7200.0}},
    )
    assert (v2.number, v2.parent, v2.author, v2.message) == (2, 1, "bob", "heavier base mass")
    info, ds = get_version(store, "cal", 2)
    assert ds.parameters["VEH_Mass0_kg"].values == 7200.0
    assert info.content_hash == ds.content_hash() != dataset.content_hash()
    # version 1 is untouched
    assert get_version(store, "cal", 1)[1] == dataset
    cal = get_calibration(store, "cal")
    assert (cal.head_version, cal.version_count, cal.last_author, cal.parameter_count) == (2, 2, "bob", 9)


def test_two_writers_on_same_base_one_conflicts_nothing_lost(store):
    # both loaded head 1; alice writes first
    create_version(
        store, "cal", base_version=1, author="alice", message="a", changes={"VEH_Mass0_kg": {"values": 7000.0}}
    )
    with pytest.raises(Conflict) as exc:
        create_version(
            store,
            "cal",
            base_version=1,
            author="bob",
            message="b",
            changes={"AMT_ShiftTime_s": {"values": [0.3, 0.3, 0.3]}},
        )
    assert exc.value.head_version == 2
    diff = exc.value.diff
    assert (diff.from_version, diff.to_version) == (1, 2)
    assert [c.parameter for c in diff.changed] == ["VEH_Mass0_kg"]
    assert diff.changed[0].cells[0].model_dump() == {"cell": [], "old": 6800.0, "new": 7000.0}
    assert [v.number for v in list_versions(store, "cal")] == [1, 2]
    assert get_version(store, "cal", 2)[1].parameters["AMT_ShiftTime_s"].values == [0.4, 0.35, 0.5]
    # bob merges onto the head
    v3 = create_version(
        store,
        "cal",
        base_version=2,
        author="bob",
        message="b",
        changes={"AMT_ShiftTime_s": {"values": [0.3, 0.3, 0.3]}},
    )
    ds = get_version(store, "cal", 3)[1]
    assert v3.number == 3 and ds.parameters["VEH_Mass0_kg"].values == 7000.0
    assert ds.parameters["AMT_ShiftTime_s"].values == [0.3, 0.3, 0.3]


def test_concurrent_writers_on_a_file_database(tmp_path, dataset):
    """Real concurrency: N threads, separate connections, same base: exactly one wins."""
    engine = make_engine(f"sqlite:///{tmp_path / 'store.sqlite3'}")
    init_db(engine)
    with Session(engine) as s:
        create_calibration(s, "cal", author="seed", dataset=dataset)
    barrier = threading.Barrier(4)
    results: dict[int, object] = {}

    def writer(k: int) -> None:
        with Session(engine) as s:
            barrier.wait()
            try:
                results[k] = create_version(
                    s,
                    "cal",
                    base_version=1,
                    author=f"w{k}",
                    message=str(k),
                    changes={"VEH_Mass0_kg": {"values": 7000.0 + k}},
                )
            except Exception as exc:  # noqa: BLE001 - recorded and asserted below
                results[k] = exc

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    winners = [k for k, r in results.items() if not isinstance(r, Exception)]
    losers = [r for r in results.values() if isinstance(r, Exception)]
    assert len(winners) == 1, results
    assert all(isinstance(r, Conflict) and r.head_version == 2 for r in losers), losers
    with Session(engine) as s:
        assert [v.number for v in list_versions(s, "cal")] == [1, 2]
        assert get_version(s, "cal", 2)[1].parameters["VEH_Mass0_kg"].values == 7000.0 + winners[0]
        mode = s.connection().exec_driver_sql("PRAGMA journal_mode").scalar()
        fk = s.connection().exec_driver_sql("PRAGMA foreign_keys").scalar()
    assert (mode, fk) == ("wal", 1)
    engine.dispose()


def test_release_freezes_a_version(store, engine):
    create_version(
        store, "cal", base_version=1, author="bob", message="m", changes={"VEH_Mass0_kg": {"values": 7000.0}}
    )
    r = release_version(store, "cal", 2, author="carol")
    assert r.released and r.released_at is not None
    assert release_version(store, "cal", 2).released_at == r.released_at  # idempotent
    cal = get_calibration(store, "cal")
    assert cal.reference_version == 2
    with pytest.raises(Frozen):
        delete_version(store, "cal", 2)
    with pytest.raises(Frozen):
        delete_calibration(store, "cal")
    # the database itself refuses to change or delete it, whatever the caller
    raw = engine.raw_connection()
    blob = "x'00'" if engine.dialect.name == "sqlite" else "'\\x00'::bytea"
    try:
        for sql in (
            "UPDATE calib_version SET message = 'x' WHERE number = 2",
            f"UPDATE calib_version_data SET data = {blob} WHERE number = 2",
            "DELETE FROM calib_version_data WHERE number = 2",
            "UPDATE calib_change SET change = 'removed' WHERE number = 2",
            "UPDATE calib_version SET released_at = NULL WHERE number = 2",
            "DELETE FROM calib_version WHERE number = 2",
            "DELETE FROM calib_calibration",
        ):
            with pytest.raises(DB_ERRORS, match="immutable|frozen"):
                raw.driver_connection.execute(sql)
            raw.driver_connection.rollback()  # PostgreSQL: the failed statement aborted the transaction
    finally:
        raw.close()
    assert get_version(store, "cal", 2)[0].released
    assert get_version(store, "cal", 2)[1].parameters["VEH_Mass0_kg"].values == 7000.0
    # work continues on a new version
    v3 = create_version(
        store,
        "cal",
        base_version=2,
        author="bob",
        message="after release",
        changes={"VEH_Mass0_kg": {"values": 7100.0}},
    )
    assert v3.number == 3 and not v3.released
    d = compare_with_reference(store, "cal")
    assert (d.from_version, d.to_version) == (2, 3)
    assert d.changed[0].cells[0].model_dump() == {"cell": [], "old": 7000.0, "new": 7100.0}


def test_unreleased_versions_are_immutable_too(store, engine):
    raw = engine.raw_connection()
    try:
        with pytest.raises(DB_ERRORS, match="immutable"):
            raw.driver_connection.execute("UPDATE calib_version SET author = 'mallory' WHERE number = 1")
    finally:
        raw.close()


def test_delete_head_version_only(store):
    create_version(store, "cal", base_version=1, author="b", message="2", changes={"VEH_Mass0_kg": {"values": 7000.0}})
    create_version(store, "cal", base_version=2, author="b", message="3", changes={"VEH_Mass0_kg": {"values": 7100.0}})
    with pytest.raises(Conflict):
        delete_version(store, "cal", 2)
    delete_version(store, "cal", 3)
    cal = get_calibration(store, "cal")
    assert (cal.head_version, cal.version_count, cal.last_message) == (2, 2, "2")
    assert [h.version for h in parameter_history(store, "cal", "VEH_Mass0_kg")] == [1, 2]


def test_diff_per_cell_axis_added_removed(store, dataset):
    grade = dataset.parameters["EST_GradeComp_sin"]
    rows = [list(r) for r in grade.values]
    rows[2][1] = 0.09
    create_version(
        store,
        "cal",
        base_version=1,
        author="b",
        message="m",
        changes={
            "EST_GradeComp_sin": {"values": rows, "y": [-1.0, 0.0, 1.5, 2.0]},
            "SHFT_Up12_kmh": {"unit": "mph", "max": 100.0},
            "NEW_Param": {"kind": "array", "values": [1.0, 2.0], "group": "X"},
            "EST_Block2D": None,
        },
        definitions=True,  # unit and max are the definition: not allowed in a plain value edit
    )
    d = diff_versions(store, "cal", 1, 2)
    assert d.added == ["NEW_Param"] and d.removed == ["EST_Block2D"] and not d.fuzzy_changed
    by = {c.parameter: c for c in d.changed}
    assert set(by) == {"EST_GradeComp_sin", "SHFT_Up12_kmh"}
    g = by["EST_GradeComp_sin"]
    assert sorted(g.fields) == ["values", "y"]
    assert [c.model_dump() for c in g.cells] == [{"cell": [2, 1], "old": 0.08, "new": 0.09}]
    assert [a.model_dump() for a in g.axis_changes] == [{"axis": "y", "index": 2, "old": 1.0, "new": 1.5}]
    s = by["SHFT_Up12_kmh"]
    assert sorted(s.fields) == ["max", "unit"] and s.meta == {"unit": ["km/h", "mph"], "max": [120.0, 100.0]}
    # reverse diff mirrors it; diff with itself is empty
    r = diff_versions(store, "cal", 2, 1)
    assert r.added == ["EST_Block2D"] and r.removed == ["NEW_Param"]
    assert diff_versions(store, "cal", 2, 2).empty


def test_diff_shape_change_carries_old_and_new(dataset):
    b = dataset.model_copy(deep=True)
    b.parameters["AMT_ShiftTime_s"] = b.parameters["AMT_ShiftTime_s"].model_copy(update={"values": [1.0, 2.0]})
    d = diff_datasets(dataset, b)
    ch = d.changed[0]
    assert ch.old == [0.4, 0.35, 0.5] and ch.new == [1.0, 2.0] and ch.cells == []


def test_fuzzy_change_recompiles_derived_map_and_history(store, dataset):
    fz = dataset.fuzzy.model_copy(deep=True)
    fz.rules[0][0] = "M"  # small mass on a flat road now fires M (peak 5 km/h)
    v2 = create_version(
        store,
        "cal",
        base_version=1,
        author="dana",
        message="later upshift when empty",
        fuzzy=fz,
        derive=peak_offset_map,
    )
    ds = get_version(store, "cal", v2.number)[1]
    assert ds.fuzzy.rules[0][0] == "M"
    assert ds.parameters["FZY_OffsetMap"].values[0][0] == 5.0  # was 0.0 (VS)
    d = diff_versions(store, "cal", 1, 2)
    assert d.fuzzy_changed and [c.parameter for c in d.changed] == ["FZY_OffsetMap"]
    hist = parameter_history(store, "cal", "FZY_OffsetMap")
    assert [(h.version, h.change, h.author) for h in hist] == [(1, "added", "alice"), (2, "changed", "dana")]
    assert [h.version for h in parameter_history(store, "cal", "@fuzzy")] == [1, 2]


def test_parameter_history_who_when_why(store):
    create_version(
        store,
        "cal",
        base_version=1,
        author="bob",
        message="other",
        changes={"AMT_ShiftTime_s": {"values": [0.3, 0.3, 0.3]}},
    )
    create_version(
        store, "cal", base_version=2, author="carol", message="raise mass", changes={"VEH_Mass0_kg": {"values": 7000.0}}
    )
    create_version(store, "cal", base_version=3, author="dave", message="drop it", changes={"VEH_Mass0_kg": None})
    hist = parameter_history(store, "cal", "VEH_Mass0_kg")
    assert [(h.version, h.author, h.message, h.change) for h in hist] == [
        (1, "alice", "initial", "added"),
        (3, "carol", "raise mass", "changed"),
        (4, "dave", "drop it", "removed"),
    ]
    assert hist[0].created_at <= hist[1].created_at <= hist[2].created_at
    with pytest.raises(NotFound):
        parameter_history(store, "cal", "NEVER_THERE")


def test_rollback_is_a_new_version(store, dataset):
    create_version(store, "cal", base_version=1, author="b", message="m", changes={"VEH_Mass0_kg": {"values": 7000.0}})
    v3 = rollback_version(store, "cal", to_version=1, base_version=2, author="b")
    assert v3.number == 3 and v3.parent == 2 and v3.message == "roll back to v1"
    assert get_version(store, "cal", 3)[1] == dataset
    assert v3.content_hash == get_version(store, "cal", 1)[0].content_hash
    assert [v.number for v in list_versions(store, "cal")] == [1, 2, 3]


def test_create_calibration_copy_and_errors(store):
    create_version(store, "cal", base_version=1, author="b", message="m", changes={"VEH_Mass0_kg": {"values": 7000.0}})
    info = create_calibration(
        store, "cal.heavy", author="eve", from_calibration="cal", from_version=2, description="heavy truck"
    )
    assert (info.head_version, info.description, info.last_message) == (1, "heavy truck", "copied from cal v2")
    assert get_version(store, "cal.heavy", 1)[1] == get_version(store, "cal", 2)[1]
    with pytest.raises(AlreadyExists):
        create_calibration(store, "cal", author="eve", from_calibration="cal")
    with pytest.raises(NotFound):
        create_calibration(store, "x", author="eve", from_calibration="nope")
    with pytest.raises(NotFound):
        create_calibration(store, "x", author="eve", from_calibration="cal", from_version=9)
    assert [c.name for c in list_calibrations(store)] == ["cal", "cal.heavy"]
    with pytest.raises(NotFound):
        get_version(store, "cal", 99)
    with pytest.raises(NotFound):
        create_version(store, "cal", base_version=99, author="b", changes={})


def test_seed_if_empty(session, dataset):
    info = seed_if_empty(session, dataset, derive=peak_offset_map)
    assert info is not None and info.name == "paper-default" and info.last_author == "ShiftCal"
    assert seed_if_empty(session, small_dataset()) is None
    assert [c.version_count for c in list_calibrations(session)] == [1]


def test_listing_follows_writes_releases_and_deletes(store, dataset):
    """Listing keeps the versions it has seen; it must still show every later change exactly."""
    assert [v.number for v in list_versions(store, "cal")] == [1]
    create_version(store, "cal", base_version=1, author="b", message="2", changes={"VEH_Mass0_kg": {"values": 7e3}})
    create_version(store, "cal", base_version=2, author="b", message="3", changes={"VEH_Mass0_kg": {"values": 8e3}})
    listed = list_versions(store, "cal")
    assert [(v.number, v.parent, v.message, v.released) for v in listed] == [
        (1, None, "initial", False),
        (2, 1, "2", False),
        (3, 2, "3", False),
    ]
    release_version(store, "cal", 2)
    assert [v.released for v in list_versions(store, "cal")] == [False, True, False]
    old3 = list_versions(store, "cal")[2]
    delete_version(store, "cal", 3)
    assert [v.number for v in list_versions(store, "cal")] == [1, 2]
    create_version(store, "cal", base_version=2, author="c", message="new 3", changes={"VEH_Mass0_kg": {"values": 9e3}})
    new3 = list_versions(store, "cal")[2]
    assert (new3.message, new3.author) == ("new 3", "c") and new3.content_hash != old3.content_hash
    assert new3.content_hash == get_version(store, "cal", 3)[0].content_hash
    assert [v.number for v in list_versions(store, "cal", newest_first=True, limit=2)] == [3, 2]
    assert [v.number for v in list_versions(store, "cal", offset=1, limit=1)] == [2]
    with pytest.raises(Exception):  # noqa: B017 - shared objects are frozen
        new3.message = "x"


def test_listing_does_not_leak_between_databases(dataset):
    engines = [make_engine("sqlite://") for _ in range(2)]
    for k, e in enumerate(engines):
        init_db(e)
        with Session(e) as s:
            create_calibration(s, "cal", author=f"db{k}", dataset=dataset)
            assert [v.author for v in list_versions(s, "cal")] == [f"db{k}"]
    with Session(engines[0]) as s:
        assert [v.author for v in list_versions(s, "cal")] == ["db0"]
    for e in engines:
        e.dispose()


def test_out_of_range_version_is_not_found(store):
    for n in (0, -1, 2**70):
        with pytest.raises(NotFound):
            get_version(store, "cal", n)
