"""Large parameters stored once by content: size, round trips, sharing and clean-up (schema 2)."""

from __future__ import annotations

import zlib

import pytest
from sqlalchemy import text

from backend.tcu.defaults import paper_default_dataset
from backend.tcu.fuzzy import with_compiled_offset_map
from calib_store import repository as repo
from calib_store.errors import Frozen
from calib_store.store import create_calibration, create_version, delete_calibration, delete_version, get_version

MAP = "FZY_OffsetMap"  # 99 × 99, derived from the fuzzy system: ~90 kB of JSON


@pytest.fixture
def paper(session):
    ds = with_compiled_offset_map(paper_default_dataset())
    create_calibration(session, "paper", author="alice", dataset=ds, derive=with_compiled_offset_map)
    return ds


def _count(session, sql):
    return session.connection().execute(text(sql)).scalar_one()


def _edit_scalar(session, base, value, name="paper"):
    return create_version(
        session,
        name,
        base_version=base,
        author="bob",
        message=f"initial mass {value}",
        changes={"MEST_InitMass_kg": {"values": value}},
        derive=with_compiled_offset_map,
    )


def test_unchanged_large_map_is_stored_once_and_versions_stay_small(session, paper):
    for i in range(8):
        _edit_scalar(session, i + 1, 6801.0 + i)
    assert _count(session, "SELECT COUNT(*) FROM calib_blob") == 1
    assert _count(session, "SELECT COUNT(*) FROM calib_blob_ref") == 9
    # each version's own row is the small rest of the dataset; the map would be ~26 kB compressed
    largest = _count(session, "SELECT MAX(LENGTH(data)) FROM calib_version_data")
    full = len(zlib.compress(paper.model_dump_json().encode(), 1))
    map_alone = len(zlib.compress(paper.parameters[MAP].model_dump_json().encode(), 1))
    assert largest < full - 0.8 * map_alone, (largest, full, map_alone)  # the map is not in the row
    # and every version reads back whole, with the map, under its content hash
    for n in (1, 5, 9):
        info, ds = get_version(session, "paper", n)
        assert ds.parameters[MAP] == paper.parameters[MAP]
        assert ds.content_hash() == info.content_hash
    assert get_version(session, "paper", 9)[1].parameters["MEST_InitMass_kg"].values == 6808.0


def test_an_edited_map_is_a_new_blob_and_both_versions_keep_their_own(session, paper):
    fz = paper.fuzzy.model_dump()
    fz["rules"][2][0] = "VB"
    create_version(
        session, "paper", base_version=1, author="bob", message="rule", fuzzy=fz, derive=with_compiled_offset_map
    )
    assert _count(session, "SELECT COUNT(*) FROM calib_blob") == 2
    old, new = get_version(session, "paper", 1)[1], get_version(session, "paper", 2)[1]
    assert old.parameters[MAP] == paper.parameters[MAP]
    assert new.parameters[MAP] != old.parameters[MAP]
    assert new.fuzzy.rules[2][0] == "VB"


def test_deleting_versions_and_calibrations_drops_only_unreferenced_blobs(session, paper):
    fz = paper.fuzzy.model_dump()
    fz["rules"][2][0] = "VB"
    create_version(session, "paper", base_version=1, author="bob", fuzzy=fz, derive=with_compiled_offset_map)
    create_calibration(session, "copy", author="carol", from_calibration="paper", from_version=1)
    assert _count(session, "SELECT COUNT(*) FROM calib_blob") == 2
    delete_version(session, "paper", 2)  # its map is referenced by nothing else
    assert _count(session, "SELECT COUNT(*) FROM calib_blob") == 1
    delete_calibration(session, "paper")  # v1's map is still the copy's
    assert _count(session, "SELECT COUNT(*) FROM calib_blob") == 1
    assert get_version(session, "copy", 1)[1].parameters[MAP] == paper.parameters[MAP]
    delete_calibration(session, "copy")
    assert _count(session, "SELECT COUNT(*) FROM calib_blob") == 0


def test_a_referenced_blob_cannot_be_deleted_or_changed(session, paper):
    conn = session.connection()
    with pytest.raises(Exception, match="(?i)foreign key"):
        conn.execute(text("DELETE FROM calib_blob"))
    session.rollback()
    with pytest.raises(Exception, match="immutable"):
        session.connection().execute(text("UPDATE calib_blob SET data = :d"), {"d": b"\x00"})
    session.rollback()
    with pytest.raises(Frozen):
        repo.release_version(session, "paper", 1, author="alice")
        delete_calibration(session, "paper")
    assert get_version(session, "paper", 1)[1].parameters[MAP] == paper.parameters[MAP]


def test_schema_1_rows_and_small_datasets_stay_plain_compressed_json(session, paper):
    small = paper.model_copy(update={"parameters": {k: v for k, v in paper.parameters.items() if k != MAP}})
    data, blobs = repo.encode_dataset(small)
    assert blobs == {} and repo.decode_dataset(data) == small  # no session needed: schema 1 form
    data, blobs = repo.encode_dataset(paper)
    assert len(blobs) == 1
    with pytest.raises(ValueError, match="needs a session"):
        repo.decode_dataset(data)
    assert repo.decode_dataset(data, session) == paper


def test_a_text_that_looks_like_a_placeholder_is_stored_whole(session, paper):
    fake = '"@blob:' + "0" * 64 + '"'
    p = paper.parameters["MEST_InitMass_kg"].model_copy(update={"description": fake.strip('"')})
    ds = paper.model_copy(update={"parameters": {**paper.parameters, "MEST_InitMass_kg": p}})
    data, blobs = repo.encode_dataset(ds)
    assert blobs == {} and repo.decode_dataset(data) == ds
