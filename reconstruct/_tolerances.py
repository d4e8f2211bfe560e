"""Every numerical tolerance of the package, in one place.

Each constant says what it is relative to and where it is used. The 2D
metric average's are in pixels of the grid at hand, used in
``_average2d``. Parameters a caller may tune (iteration counts, the
projection's own step and tolerance in ``surface``) stay parameters.
This module imports nothing of the package, so that every layer may use it.
"""

import sys

#: Relative tolerance (times the largest coordinate magnitude) under which
#: two 1D results are taken as equal, e.g. when ``cancel`` checks its answer.
INTERVAL_RTOL = 1e-9

#: Relative size (times the coordinate magnitude) of floating-point rounding
#: in 1D set arithmetic: holes narrower than this, or overlapping by less,
#: come from rounding and are not structure.
ROUNDING_RTOL = 64 * sys.float_info.epsilon

#: 2D metric average (_distance_normals), as cosines: neighbours whose
#: normals agree this much are on the same side of the boundary; a fitted
#: normal is kept when it agrees with the model's this much and its
#: gradient is of unit length within PULL_GRADIENT_SLACK.
PULL_SAME_SIDE = 0.7
PULL_SAME_SIDE_FIT = 0.94
PULL_GRADIENT_SLACK = 0.2

#: _average2d.directed_hausdorff: where at most one pixel in
#: HAUSDORFF_SEARCH_SHARE of the box lies in A but not in B, it searches
#: HAUSDORFF_SEARCH_REACH pixels around each instead of transforming B.
HAUSDORFF_SEARCH_SHARE = 4
HAUSDORFF_SEARCH_REACH = 8

#: 2D metric average, in pixels: the Gaussian that smooths each set's
#: indicator to give the normal and sub-pixel depth of its boundary pixels.
PULL_SMOOTHING = 1.5

#: 2D metric average, in pixels: the wider Gaussian that gives the normals
#: and curvature of the boundary pixels.
PULL_NORMAL_SMOOTHING = 3.0

#: 2D metric average, in pixels: the Gaussian whose level 1/2 decides
#: membership of a pulled point; narrower than PULL_SMOOTHING, because a
#: repeated average would round corners off at the scale of this one.
PULL_MEMBER_SMOOTHING = 0.75

#: 2D metric average, in pixels: a candidate at least this far outside the
#: set pulled onto that fails is tried again with feet from the nearest
#: true boundary point (a boundary centre moved out by its depth), where
#: that is nearer than the one in front of the nearest centre, and the
#: direction from it. Towards a centre of
#: curvature the distance varies little along the boundary, so the
#: centres' half-pixel offsets pick a foot far along it, and the pull
#: goes astray sideways; nearer the boundary the direction from a
#: boundary point is too coarse, and the normal is better.
PULL_FOCAL = 12.0

#: 2D metric average: PULL_NEAREST's share that feet from the true
#: boundary points (PULL_FOCAL) keep.
PULL_FOCAL_NEAREST = 0.5

#: 2D metric average, in pixels: an average's holes up to PULL_PINHOLE
#: (or two pixels wide) that meet no hole of either operand are filled,
#: and so are all its holes up to PULL_SPECK (seam leftovers, below the
#: boundary model's resolution).
PULL_PINHOLE = 64
PULL_SPECK = 8

#: 2D metric average: a boundary pixel whose smoothed boundary curves by
#: at least this much per pixel (curvature times pixel size) is a corner.
PULL_CORNER_CURVATURE = 0.15

#: 2D metric average, in pixels: boundary pixels this close to a corner
#: are treated as the corner (their wide-Gaussian normals lean towards it).
PULL_CORNER_REACH = 6.0

#: 2D metric average, in pixels: closer than this to a corner, the distance
#: is still taken along the normal.
PULL_CORNER_MIN_DISTANCE = 1.5

#: 2D metric average, in pixels of the result: how far past a boundary of
#: the set pulled from (on its side facing the other set) a pulled point
#: still counts as inside, so that the seam between the two parts closes.
PULL_SEAM = 0.5

#: 2D metric average: the foot point b of c stays the nearest point of the
#: pulled point a while dist(a, B) >= |a - b| minus this many pixels plus
#: this fraction of the pull (an error of the normal of a few degrees moves
#: a sideways by that fraction of the pull).
PULL_NEAREST = 1.0
PULL_NEAREST_RELATIVE = 0.02

#: 2D metric average: membership of the pulled point is decided at level
#: 1/2 of the smoothed indicator, lowered by this per unit of extra relax.
PULL_MEMBERSHIP = 0.15

#: 2D metric average, in pixels: with known boundary depths, how far past
#: the tangent line a pulled point still counts as inside, per unit of
#: extra relax (the smoothed test's PULL_MEMBERSHIP, in distance).
PULL_MEMBERSHIP_DEPTH = 0.3

#: 2D metric average: the depths of the result's boundary pixels are found
#: by this many bisections along their normals (to 1/2**this of a step).
DEPTH_BISECTIONS = 4

#: 2D metric average: pixels with at least this many of their 8 neighbours
#: in the average are tested again with every tolerance multiplied by
#: PULL_RELAX, in up to PULL_RETRIES rounds (a pixel let in can enclose the
#: next one; each pixel is tried once).
PULL_ENCLOSED = 6
PULL_RETRIES = 10
PULL_RELAX = 3.0

#: Minkowski average of Sections: the weight is taken to the nearest
#: multiple of 1/this (sums are then exact on a lattice of 1/this pixel).
MINKOWSKI_DENOMINATOR = 8

#: Interpolation from 1D sections: relative size (times the largest
#: coordinate magnitude, at least 1) under which two values count as one:
#: ties of nearest points in the metric pairs, the imaginary part of a
#: real root of the cubics' difference, two samples at one y.
INTERP_RTOL = 1e-12

#: Interpolation from 1D sections: the imaginary part under which a root of
#: the derivative of the reflected polynomial p_{2k-1}(y) counts as real.
INTERP_ROOT_IMAG = 1e-9

#: Row schemes, in pixels: an interval end this close past a pixel centre
#: still includes it, so that ends computed at pixel centres round back.
ROW_PIXEL_TOL = 1e-9
#: Meshes are stored in 32-bit floats (every output format here), whose
#: spacing at a coordinate of magnitude M is M * 2**-23. A stack is refused
#: when that spacing at its farthest point exceeds 1/this of its finest step
#: (pixel or section gap): the stored mesh would lose its own detail.
FLOAT32_STEPS = 16
#: Meshes are read back by programs that join corners closer than a fixed
#: tolerance (trimesh: ``tol.merge``, 1e-8): a pixel under this many of it
#: makes a mesh whose corners they join into a broken one.
READER_MERGE_STEPS = 10
#: In the mesh's units: trimesh's ``tol.merge``, how close corners are
#: that it joins on reading.
READER_MERGE = 1e-8
#: read, in the input's units: the largest coordinate a 32-bit float holds
#: (every mesh format here stores them).
COORDINATE_LIMIT = 3.4028234663852886e38
#: Grid.covering, in pixels: a bound within this of a pixel-size multiple
#: is on it (rounding must not push it onto the next pixel).
GRID_SNAP = 1e-9
#: pipeline.resample and labels_out, in steps: a z range within this of a
#: whole number of z steps is that many steps.
Z_STEP_SLACK = 1e-9
#: evaluate, in physical units of z: refined z this close to an end of the
#: interior range count as inside it.
Z_MATCH = 1e-12
#: mesh.mesh_section, relative to the mesh's z extent (at least 1): a plane
#: this close to the bottom cap is moved this far inside it.
CAP_NUDGE = 1e-6
#: read (RTSTRUCT), in the file's millimetres: a contour whose z varies by
#: more is not planar.
CONTOUR_PLANARITY = 1e-3
#: read (RTSTRUCT), relative to a contour's extent: a node of its noded
#: edges this close to one of its vertices is that vertex (the contour
#: touches itself there rather than crossing).
CONTOUR_TOUCH_RTOL = 1e-9
#: slicejson, relative to the larger of a ring's z and its extent: a
#: point's third coordinate this close to its section's z lies in its plane.
RING_PLANARITY_RTOL = 1e-6
#: read, relative: a pixel size this close to a 1-2-5 step is that step.
PIXEL_STEP_RTOL = 1e-9
#: read (Reconstruct series), relative to a trace's largest coordinate
#: magnitude (at least 1): Newton's inverse of a nonlinear section
#: transform has converged when the forward map of its points lies this
#: close to the stored points in each coordinate; Reconstruct's own
#: iteration stops at 5e-10 absolute.
SERIES_INVERSE_RTOL = 1e-13
#: read (Reconstruct series): Newton steps of that inverse at most.
SERIES_INVERSE_STEPS = 60
#: section.polygons, in pixels: the simplification that drops the collinear
#: midpoints of marching-squares contours (far below the 0.35 pixel
#: clearance between a contour and any pixel centre).
RING_SIMPLIFY = 0.05
#: 2D metric average: floors that keep divisions finite (gradient norms in
#: smoothed-indicator units per physical unit; gaps relative to the pixel).
SLOPE_FLOOR = 1e-12
GAP_FLOOR = 1e-12
#: 2D metric average: the smoothed indicator is clipped this far inside
#: (0, 1) before its inverse normal CDF gives a depth.
INDICATOR_CLIP = 1e-6
#: surface.project_to_surface: the squared gradient norm's floor.
GRADIENT_FLOOR = 1e-24
#: _average2d, cubic and ends, in physical units (or their squares): the
#: floor of a vector's length or a divisor, so that a zero vector divides
#: to zero, not to NaN; far below any length a grid holds.
LENGTH_FLOOR = 1e-300
#: ends, in pixels: what the scheme left of a hole or part that ends may
#: stray this far outside its footprint.
END_FOOTPRINT_MARGIN = 2
#: ends, relative: two end sections' areas this close are equal, and the
#: law between them is the symmetric one.
AREA_RATIO_RTOL = 1e-12
#: ends, relative to the deepest sample of a closing cap: two parts' samples
#: this close are one layer (they differ by rounding alone).
CAP_LAYER_RTOL = 1e-6
#: ends, relative to an end's depth: a sample this far beyond the tip is
#: the tip's own (the rounding of z).
TIP_DEPTH_RTOL = 1e-9
#: debris, in pixels: a refined z this close to an input section's is that
#: section.
DEBRIS_Z_MATCH = 1e-9
#: stack.default_levels, in levels: a spacing this close under 2**k pixels
#: counts as 2**k (decimal z round below it: z = 0.1, 2.7, 5.3 over pixels
#: of 0.65 are 3.999... pixels apart).
LEVELS_SLACK = 1e-9
#: surface.surface_distance, relative to the bounding box's largest side:
#: the half-width of the shell sampled around the exact surface.
SURFACE_BAND = 0.02

#: The exact sections written by ``jobs.sample_document`` are simplified
#: to the pixel size they are meant for divided by this: far finer than
#: the pixels they will be read at.
SAMPLE_FINER = 20

#: Links (``_links.motion_of``): a one-to-one pair is averaged in its
#: moving frame when the motion moves a point of the part by MOTION_PIXELS
#: pixels or more, and the second part moved back by it differs from the
#: first by at most MOTION_GAIN of what it differs in place; the axis of a
#: part turns with it where the part's principal moments differ by
#: MOTION_ELONGATION times or more.
MOTION_PIXELS = 0.5
MOTION_GAIN = 0.5
MOTION_ELONGATION = 2.0

#: Links between sections (``_links``), in pixels: a part smaller than
#: this is below what the grid resolves as a body (the plain metric
#: average of thin arcs leaves specks of 2 to 12 pixels near the shell's
#: top): it always continues in the nearest part of the other section.
SPECK_PIXELS = 16
#: debris, in pixels: a hole or a part of a refined section with fewer
#: pixels than this (or thinner than 2 pixels) is at pixel scale, below
#: what the averages resolve.
DEBRIS_PIXELS = 16


# End models (``ends``).
#: A part is star-shaped about its centre (and closes towards it) when its
#: homotheties towards the centre leave at most this fraction of its
#: pixels outside it: digital rounding, not a notch.
END_STAR_LEAK = 0.01
#: An area law whose tip lies at most this many times the distance to the
#: next section out is brought back before that section; farther, the
#: sections do not say that the part ends there, and it ends flat.
TIP_SLACK = 1.5
#: The fraction of the distance to the next section that a cap leaves free,
#: so the caps of two runs never meet at the empty section between them.
TIP_MARGIN = 0.01
#: In pixels: an end whose tip lies less far out than this is flat.
TIP_MIN = 0.05

#: cubic, in pixels: how close to a section's boundary a point is placed by
#: the side of the nearest boundary point's tangent rather than by its pixel.
CUBIC_TANGENT_REACH = 2.0
#: cubic, a fraction: at a run's end section, the area's parabola through
#: the three sections there may rise this much above the larger area of the
#: end gap for its law to be used (a ball cut by three sections needs up to
#: 1/8, where the gap holds its equator; drawn contours that do not end
#: smoothly would make more).
CUBIC_END_BULGE = 0.25
#: cubic, a fraction: the parabola through the areas of a run's first three
#: sections must give the fourth's within this for the area law to be used
#: (the areas of a ball's or an ellipsoid's sections are a parabola in z;
#: drawn contours that end where the drawing stopped are not).
CUBIC_END_FIT = 0.1

#: cubic scheme, in pixels and relative to the pair's length: a vertex of
#: the linear average is explained by the pair of its nearest boundary
#: points in the two sections when their chord passes this close to it.
CUBIC_CHORD = 1.5
CUBIC_CHORD_RELATIVE = 0.1
#: cubic scheme, in pixels: a chain step from x to its nearest point y in
#: the next section holds when y's nearest point back lies this close to
#: x (or within half the step).
CUBIC_MUTUAL = 1.5
#: cubic scheme, in pixels: a point this close to a section's boundary
#: lies on it (a boundary that two sections share stays where it is).
CUBIC_SAME = 0.5

#: volume, in pixels: a layer where marching cubes reads at most one pixel
#: of its box in VOLUME_BAND_SHARE has those pixels' distances searched
#: within VOLUME_BAND_REACH pixels around each (with more, the two
#: transforms cost less). The search gives the transforms' distances bit
#: for bit or none, so these set where it is used, not what it finds.
VOLUME_BAND_SHARE = 4
VOLUME_BAND_REACH = 8

#: section (rasterising a ring), relative to its largest coordinate
#: magnitude plus 1: a pixel centre this close to a crossing, a vertex or
#: an edge as flat is left to shapely's exact predicate.
RASTER_RTOL = 1e-9

#: records.Convergence.within_a_pixel, relative to the pixel size: a
#: maximal error this little over one pixel is within it (rounding).
PIXEL_MATCH_RTOL = 1e-9

#: analytic, relative to a shape's z range: a spacing that divides it to
#: within this divides it.
SPACING_DIVIDES_RTOL = 1e-9

#: read (masks, arrays), relative: a spacing or z given on the command
#: line that agrees with the file's to within this agrees with it.
SPACING_AGREE_RTOL = 1e-9

#: read (masks), in pixels, chessboard: how far an anti-aliased mask's
#: grey edge pixels may lie from its background and from its inside.
ANTIALIAS_BAND = 2

#: read (polygons), in pixels: a structure none of whose parts covers this
#: much area is not resolved by its grid; meshed, its parts would be
#: pixels, not their shape.
RESOLVED_PART_PIXELS = 1.0

#: read (Reconstruct series), relative to the magnitude of its two terms:
#: an affine part whose determinant is this small is singular.
SERIES_SINGULAR_RTOL = 1e-12

#: rtstruct_out, in the plan's millimetres: a contour and an image this
#: close in z lie on one slice.
CT_POSITION_TOLERANCE = 0.01
#: rtstruct_out, in direction cosines: an image orientation within this of
#: (1, 0, 0, 0, 1, 0) is axial.
CT_AXIAL_ATOL = 1e-4

#: jobs, in units of the third significant digit: a suggested size rounds
#: up past this, so that a size already of three digits stays as it is.
ROUND_UP_SLACK = 1e-9
