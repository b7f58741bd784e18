"""The store with the real ``paper-default`` dataset and the real fuzzy compiler of the TCU."""

from __future__ import annotations

import pytest
from sqlmodel import Session
from store_fixtures import assert_valid_cdfx

import backend.sim  # noqa: F401  (import order: backend.tcu.defaults -> estimators -> backend.sim)
from backend.tcu.defaults import paper_default_dataset
from backend.tcu.fuzzy import with_compiled_offset_map
from calib_store.errors import NoChange
from calib_store.store import (
    ValidationFailed,
    create_version,
    export_version,
    get_version,
    import_file,
    init_db,
    list_versions,
    make_engine,
    seed_if_empty,
    validate_dataset,
)


@pytest.fixture
def paper():
    engine = make_engine("sqlite://")
    init_db(engine)
    with Session(engine) as s:
        info = seed_if_empty(s, paper_default_dataset(), derive=with_compiled_offset_map)
        assert info is not None and info.name == "paper-default"
        yield s
    engine.dispose()


def test_paper_default_is_plausible():
    ds = paper_default_dataset()
    assert validate_dataset(ds) == []
    assert ds.parameters["FZY_OffsetMap"].derived
    for name in ("SHFT_Up12_kmh", "SHFT_Up23_kmh", "SHFT_Dn21_kmh", "SHFT_Dn32_kmh"):
        assert ds.parameters[name].kind == "curve"


def test_seeded_dataset_is_the_default(paper):
    assert get_version(paper, "paper-default", 1)[1] == paper_default_dataset()


@pytest.mark.parametrize("fmt", ["dcm", "cdfx", "json"])
def test_round_trip_of_the_default(paper, fmt):
    info1, before = get_version(paper, "paper-default", 1)
    content, _, filename = export_version(paper, "paper-default", 1, fmt)
    with pytest.raises(NoChange) as refused:  # the re-import hashes to v1: a no-op, refused with the report
        import_file(
            paper, "paper-default", filename, content, author="t", base_version=1, derive=with_compiled_offset_map
        )
    assert refused.value.report.skipped == []
    assert get_version(paper, "paper-default")[0].content_hash == info1.content_hash


def test_default_cdfx_is_valid_against_the_asam_dtd(paper):
    assert_valid_cdfx(export_version(paper, "paper-default", 1, "cdfx")[0])  # skips without ../shared's DTD


@pytest.mark.slow
def test_fuzzy_edit_recompiled_by_the_tcu_compiler(paper):
    """Rule S/S (light truck, flat road) now fires VB: the compiled map's corner is VB's centroid."""
    _, ds = get_version(paper, "paper-default", 1)
    fz = ds.fuzzy.model_copy(deep=True)
    fz.rules[0][0] = "VB"
    vb = next(s for s in fz.offset.sets if s.name == "VB")
    v = create_version(
        paper, "paper-default", base_version=1, author="t", message="fz", fuzzy=fz, derive=with_compiled_offset_map
    )
    old = ds.parameters["FZY_OffsetMap"]
    new = get_version(paper, "paper-default", v.number)[1].parameters["FZY_OffsetMap"]
    assert (new.x[0], new.y[0]) == (fz.mass.universe[0], fz.grade.universe[0])
    assert old.values[0][0] == pytest.approx(0.0, abs=fz.output_resolution)
    assert new.values[0][0] == pytest.approx((vb.a + vb.b + vb.c) / 3, abs=fz.output_resolution)


def test_compiler_refusal_becomes_a_problem(paper):
    """Sets that leave part of the universe uncovered pass the ordering rules but the compiler refuses them;
    the refusal is reported as a problem, nothing is written."""
    _, ds = get_version(paper, "paper-default", 1)
    fz = ds.fuzzy.model_copy(deep=True)
    lo, hi = fz.mass.universe
    for s in fz.mass.sets:  # squeeze every mass set into the lower tenth of the universe
        s.a, s.b, s.c = lo, lo, lo + (hi - lo) * 0.1
    before = list_versions(paper, "paper-default")
    with pytest.raises(ValidationFailed) as exc:
        create_version(paper, "paper-default", base_version=1, author="t", fuzzy=fz, derive=with_compiled_offset_map)
    assert [p.parameter for p in exc.value.problems] == ["fuzzy"]
    assert "cover" in exc.value.problems[0].message
    assert list_versions(paper, "paper-default") == before
