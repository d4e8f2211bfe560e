"""Records: typed figures whose JSON is strict and keeps the declared order."""

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from reconstruct import records
from reconstruct.records import (
    ComparisonRow,
    Component,
    Convergence,
    ConvergenceRow,
    Fidelity,
    LeaveOneOut,
    MeshFigures,
    Postprocess,
    SectionError,
    Smoothing,
)

RECORDS = [getattr(records, name) for name in records.__all__ if name != "Record"]


@pytest.mark.parametrize("kind", RECORDS, ids=lambda k: k.__name__)
def test_every_record_is_frozen_and_its_json_follows_its_fields(kind):
    from dataclasses import FrozenInstanceError, fields

    names = [f.name for f in fields(kind)]
    record = kind(*[float("inf")] * len(names))
    assert list(record.to_json()) == names
    assert all(v is None for v in record.to_json().values())  # inf is null in strict JSON
    with pytest.raises(FrozenInstanceError):
        setattr(record, names[0], 1)


@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=6))
def test_json_of_any_numbers_is_strict(values):
    fid = Fidelity.of([SectionError(float(k), v) for k, v in enumerate(values)])
    text = json.dumps(fid.to_json(), allow_nan=False)  # raises on NaN or inf
    back = json.loads(text)
    assert [r["hausdorff"] for r in back["per_section"]] == [v if math.isfinite(v) else None for v in values]


def test_optional_parts_are_left_out_when_absent():
    assert Postprocess().to_json() == {}
    assert Postprocess(smooth=Smoothing("taubin", 10, -0.001)).to_json() == {
        "smooth": {"method": "taubin", "iterations": 10, "volume_change": -0.001}}


def test_figures_derived_from_rows():
    mesh = MeshFigures(0, 0, True, True, 2.0, 1.0, [[0, 0, 0], [1, 1, 1]], 3,
                       [Component(10, 2.5, 2, 0), Component(8, -0.5, 2, 0), Component(30, 0.1, -2, 2)])
    assert mesh.genus_counts() == "2 of genus 0, 1 of genus 2"
    loo = LeaveOneOut.of([records.DroppedSection(1, 0.5, 0.1, 0.9, False),
                          records.DroppedSection(2, 1.0, math.inf, 0.0, True)], sampled=False, interior=2, seconds=0)
    assert loo.max == math.inf and loo.empties == 1 and loo.mean_dice == pytest.approx(0.45)
    assert Fidelity.of([]).max is None
    assert ComparisonRow("x", 1.0, None, None, 0).to_json()["truth_max_interior"] is None


def test_a_convergence_study_knows_when_every_max_is_within_a_pixel():
    def study(maxima):
        return Convergence("ball", "cubic", 3, 0.01, [ConvergenceRow(h, m, m / 2) for h, m in zip((0.5, 0.25), maxima)])

    assert study((0.01, 0.01)).within_a_pixel and study((0.01, 0.003)).within_a_pixel
    assert not study((0.04, 0.01)).within_a_pixel
