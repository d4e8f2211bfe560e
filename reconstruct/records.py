"""The figures of a report as typed records.

Every stage that measures something returns one of these frozen
dataclasses: the pipeline a :class:`ReconstructionReport`, the mesh layer
:class:`MeshFigures`, the evaluation :class:`LeaveOneOut`,
:class:`TruthFigures` and :class:`Convergence`, a job the whole
:class:`ReportDocument`. Programs read their attributes; ``to_json()``
gives the strict JSON form written to report files (an infinite or NaN
number becomes null), with the fields in the order they are declared.

The module imports nothing of the package but its tolerances, so every
layer may use it.

Examples
--------
>>> SectionError(z=0.5, hausdorff=float("inf")).to_json()
{'z': 0.5, 'hausdorff': None}
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

from ._tolerances import PIXEL_MATCH_RTOL

if TYPE_CHECKING:
    from collections.abc import Iterable

__all__ = ["Record", "Component", "MeshFigures", "SectionError", "Fidelity", "RunSettings", "StackSummary",
           "EndCap", "Ends",
           "Smoothing", "Decimation", "Postprocess", "ReconstructionReport", "DroppedSection", "LeaveOneOut",
           "TruthSections", "Distances", "SurfaceDistance", "MeshToTruth", "TruthFigures", "Evaluation",
           "ConvergenceRow", "Convergence", "ComparisonRow", "JobSettings", "InputDescription", "ReportDocument",
           "RoiInfo", "SectionInfo", "Spacing", "GridInfo", "StructureInfo", "InputInfo"]

#: Field metadata of a field left out of the JSON when it is None.
OMIT_NONE = {"omit_none": True}


def _plain(value):
    if isinstance(value, Record):
        return value.to_json()
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):  # a numpy scalar
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@dataclass(frozen=True)
class Record:
    """Base of every record: ``to_json()``."""

    def to_json(self) -> dict:
        """The record as plain JSON types (dicts, lists, numbers, strings,
        None), infinite and NaN numbers as None."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.metadata.get("omit_none"):
                continue
            out[f.name] = _plain(value)
        return out


# --- the mesh ------------------------------------------------------------------------


@dataclass(frozen=True)
class Component(Record):
    """One connected component of a mesh. For a closed orientable surface
    genus = (2 - euler) / 2; a cavity has a negative volume."""

    faces: int
    volume: float
    euler: int
    genus: int


@dataclass(frozen=True)
class MeshFigures(Record):
    """What a report says about a mesh; ``per_component`` largest volume first."""

    vertices: int
    faces: int
    watertight: bool
    winding_consistent: bool
    volume: float
    area: float
    bounds: list[list[float]] | None
    components: int
    per_component: list[Component]

    def genus_counts(self) -> str:
        """``"9 of genus 0, 1 of genus 14"``: the components counted by genus."""
        counts = {}
        for c in self.per_component:
            counts[c.genus] = counts.get(c.genus, 0) + 1
        return ", ".join(f"{n} of genus {g}" for g, n in sorted(counts.items())) or "none"


# --- one reconstruction --------------------------------------------------------------


@dataclass(frozen=True)
class SectionError(Record):
    """The Hausdorff distance of one section at its z (inf: one side empty)."""

    z: float
    hausdorff: float


def _max_mean(values):
    import numpy as np

    return (max(values) if values else None), (float(np.mean(values)) if values else None)


@dataclass(frozen=True)
class Fidelity(Record):
    """Every input section against the mesh's cross-section at its z."""

    per_section: list[SectionError]
    max: float | None = None
    mean: float | None = None

    @classmethod
    def of(cls, rows: list[SectionError]) -> Fidelity:
        """The record of a list of :class:`SectionError`, with their max and mean."""
        return cls(rows, *_max_mean([r.hausdorff for r in rows]))


@dataclass(frozen=True)
class EndCap(Record):
    """One part of a run's end section and where the end model has it end."""

    run: int  #: the run (0-based) in the input stack
    side: str  #: "first" or "last" section of the run
    part: int  #: the part's number (0-based) in that section
    z: float  #: of the section
    area: float  #: of the part
    tip: float  #: the z where the close model has it end (z itself: a flat end)
    rule: str  #: what gave the tip
    volume: float | None  #: what the close model adds beyond the section
    half_volume: float | None  #: what the half model adds (None: a stack of one section has no spacing)


@dataclass(frozen=True)
class Ends(Record):
    """What the end models assume and add: the estimated tip of every part
    at every run's end, and the volume each model adds to the flat one."""

    mode: str  #: the model that was meshed
    caps: list[EndCap]  #: of :class:`EndCap`, one per part of every run's end section
    added: dict[str, float]  #: model -> volume added beyond the end sections
    #: of :class:`EndCap`: every hole or part that ends inside a run (close)
    inside: list[EndCap] = field(default_factory=list)
    volume: dict[str, float] | None = field(default=None, metadata=OMIT_NONE)  #: model -> the mesh's volume under it
    #: bodies (not meshed) and cavities (filled) below the grid's resolution
    #: (:func:`reconstruct.specks.drop_specks`)
    specks: int = 0
    #: bodies (not meshed) that meet no part of an input section
    #: (:func:`reconstruct.specks.drop_specks`)
    detached: int = 0
    #: pixel-scale holes filled and parts dropped in the refined sections,
    #: which no input section implies, and the volume that changed
    #: (:func:`reconstruct.debris.clear_debris`)
    debris_holes: int = 0
    debris_parts: int = 0
    debris_volume: float = 0.0

    @classmethod
    def of(cls, mode: str, caps: list[EndCap], inside: Iterable[EndCap] = ()) -> Ends:
        """The record of the caps, with the volume each model adds."""
        half = None if any(c.half_volume is None for c in caps) else float(sum(c.half_volume for c in caps))
        return cls(mode, caps, {"close": float(sum(c.volume for c in caps)), "half": half, "flat": 0.0}, list(inside))

    def with_volume(self, volume: float) -> Ends:
        """The record with every model's mesh volume: ``volume`` (the
        meshed model's) plus the difference of the volumes the models add
        (estimated from their cap sections, not meshed)."""
        base = volume - self.added[self.mode]
        return dataclasses.replace(self, volume={k: None if v is None else volume if k == self.mode
                                                 else max(float(base + v), 0.0) for k, v in self.added.items()})


@dataclass(frozen=True)
class RunSettings(Record):
    """How one stack was reconstructed."""

    scheme: str
    levels: int
    z_step: float | None
    ends: str
    average: str
    workers: int
    link_distance: float | None = None
    levels_from_data: bool = False  #: levels chosen by stack.default_levels


@dataclass(frozen=True)
class StackSummary(Record):
    """The input stack of a reconstruction."""

    sections: int
    runs: int
    z_range: list[float]


@dataclass(frozen=True)
class Smoothing(Record):
    method: str
    iterations: int
    volume_change: float


@dataclass(frozen=True)
class Decimation(Record):
    target_faces: int
    faces_before: int
    faces: int
    volume_change: float


@dataclass(frozen=True)
class Postprocess(Record):
    """What was done to the mesh after meshing (each None when not done)."""

    smooth: Smoothing | None = field(default=None, metadata=OMIT_NONE)
    decimate: Decimation | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class ReconstructionReport(Record):
    """The pipeline's report of one reconstruction; ``timings`` maps each
    stage to its seconds."""

    settings: RunSettings
    input: StackSummary
    refined_sections: int
    mesh: MeshFigures
    postprocess: Postprocess
    input_fidelity: Fidelity
    ends: Ends
    timings: dict[str, float]


# --- evaluation ----------------------------------------------------------------------


@dataclass(frozen=True)
class DroppedSection(Record):
    """One leave-one-out trial; an empty reconstruction is infinitely far."""

    index: int
    z: float
    hausdorff: float
    dice: float
    empty: bool


@dataclass(frozen=True)
class LeaveOneOut(Record):
    """Leave-one-out over the interior sections (``sampled``: not all of
    the ``interior`` ones were dropped)."""

    per_section: list[DroppedSection]
    max: float | None
    mean: float | None
    mean_dice: float | None
    sampled: bool
    interior: int
    seconds: float

    @classmethod
    def of(cls, rows: list[DroppedSection], *, sampled: bool, interior: int, seconds: float) -> LeaveOneOut:
        """The record of a list of :class:`DroppedSection`, with their max and means."""
        return cls(rows, *_max_mean([r.hausdorff for r in rows]), _max_mean([r.dice for r in rows])[1], sampled,
                   interior, seconds)

    @property
    def empties(self) -> int:
        """How many dropped sections were reconstructed as empty."""
        return sum(r.empty for r in self.per_section)


@dataclass(frozen=True)
class TruthSections(Record):
    """Refined sections against the true ones, over all z and over the
    shape's ``interior`` range, and at its reference heights."""

    per_z: list[SectionError]
    max: float
    max_interior: float | None
    interior: list[float]
    reference: list[SectionError]
    reference_max: float | None


@dataclass(frozen=True)
class Distances(Record):
    max: float
    mean: float
    points: int


@dataclass(frozen=True)
class SurfaceDistance(Record):
    """Two-sided distances between a mesh and an exact surface."""

    hausdorff: float
    mean: float
    mesh_to_surface: Distances
    surface_to_mesh: Distances


@dataclass(frozen=True)
class MeshToTruth(Record):
    whole: SurfaceDistance
    interior: SurfaceDistance
    interior_range: list[float]


@dataclass(frozen=True)
class TruthFigures(Record):
    shape: str
    spacing: float
    sections: TruthSections
    mesh: MeshToTruth


@dataclass(frozen=True)
class Evaluation(Record):
    """Every figure of one reconstructed structure."""

    reconstruction: ReconstructionReport
    leave_one_out: LeaveOneOut | None = None
    truth: TruthFigures | None = field(default=None, metadata=OMIT_NONE)
    evaluation_seconds: float = 0.0
    #: for a series, the object's volume as Reconstruct reports it: its
    #: traces' areas (less its holes') times their sections' thicknesses
    cavalieri_volume: float | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class ConvergenceRow(Record):
    """The errors at one spacing; ``order`` against the previous row."""

    spacing: float
    max: float
    mean: float
    order: float | None = None


@dataclass(frozen=True)
class Convergence(Record):
    """A convergence study; ``fit_order`` is the least-squares slope of
    log max error against log spacing (None with fewer than two rows)."""

    shape: str
    scheme: str
    levels: int
    pixel_size: float
    rows: list[ConvergenceRow]
    fit_order: float | None = None

    @property
    def within_a_pixel(self) -> bool:
        """Whether every maximal error is at most one pixel, where a pixel
        Hausdorff distance stops falling: the fit then says nothing of the
        scheme, and a finer pixel shows its order."""
        return all(r.max <= self.pixel_size * (1 + PIXEL_MATCH_RTOL) for r in self.rows)


# --- a job's report ------------------------------------------------------------------


@dataclass(frozen=True)
class ComparisonRow(Record):
    """One scheme of a comparison (None: an infinite distance, or no truth)."""

    scheme: str
    seconds: float
    loo_max: float | None
    loo_mean: float | None
    loo_empty: int
    truth_max_interior: float | None = None
    truth_reference_max: float | None = None
    mesh_hausdorff_interior: float | None = None
    mesh_hausdorff_whole: float | None = None  #: ends included

    @classmethod
    def of(cls, key: str, ev: Evaluation) -> ComparisonRow:
        """The row of one :class:`Evaluation`."""
        t = ev.truth
        loo = ev.leave_one_out
        return cls(key, sum(ev.reconstruction.timings.values()), loo.max, loo.mean, loo.empties,
                   t and t.sections.max_interior, t and t.sections.reference_max,
                   t and t.mesh.interior.hausdorff, t and t.mesh.whole.hausdorff)


@dataclass(frozen=True)
class JobSettings(Record):
    """The settings of a job, as the user gave them."""

    scheme: str
    levels: int | None
    z_step: float | None = None
    smooth: str | None = None
    decimate: float | int | None = None  #: a share of the faces (float) or a face count (int)
    truth: str | None = None
    link_distance: float | None = None
    ends: str = "close"


@dataclass(frozen=True)
class InputDescription(Record):
    """The input of a job; ``pixel_sizes`` by structure, and whether they
    were chosen from the data (``pixel_size_default``)."""

    path: str
    kind: str
    units: str
    pixel_size: float | None
    notes: list[str]
    pixel_sizes: dict[str, float] | None = field(default=None, metadata=OMIT_NONE)
    pixel_size_default: bool = False


@dataclass(frozen=True)
class ReportDocument(Record):
    """A job's report: every structure's :class:`Evaluation`, keyed by
    name, and for a comparison one :class:`ComparisonRow` per result."""

    version: str
    input: InputDescription
    settings: JobSettings
    structures: dict[str, Evaluation]
    comparison: list[ComparisonRow] | None = field(default=None, metadata=OMIT_NONE)


# --- what an input holds -------------------------------------------------------------


@dataclass(frozen=True)
class RoiInfo(Record):
    """One ROI of an RTSTRUCT or traced object of a series, meshable or not
    (``reason`` says why not); ``skipped`` counts its contours that are not
    closed planar, by type (an object's traces that are open or have fewer
    than 3 points, by why); ``structure`` is the name its mesh and
    ``--roi`` go by (``name``, or for ROIs that share a name
    ``"NAME #NUMBER"``)."""

    name: str
    number: int
    type: str | None
    contours: int
    skipped: dict[str, int]
    sections: int
    z_range: list[float] | None
    meshable: bool
    reason: str | None
    structure: str


@dataclass(frozen=True)
class SectionInfo(Record):
    z: float
    components: int
    holes: int
    area: float


@dataclass(frozen=True)
class Spacing(Record):
    min: float
    max: float


@dataclass(frozen=True)
class GridInfo(Record):
    shape: list[int]
    spacing: list[float]


@dataclass(frozen=True)
class StructureInfo(Record):
    """One structure as read: its sections, z, bounds and grid."""

    name: str
    sections: int
    empty_sections: int
    runs: int
    z_range: list[float]
    z_spacing: Spacing | None
    bounds: list[float]
    grid: GridInfo
    per_section: list[SectionInfo]


@dataclass(frozen=True)
class InputInfo(Record):
    """What ``reconstruct info`` says of an input."""

    input: str
    kind: str
    units: str
    pixel_size: float | None
    pixel_sizes: dict[str, float]
    structures_in_file: list[str]
    rois: list[RoiInfo]
    notes: list[str]
    structures: list[StructureInfo]
