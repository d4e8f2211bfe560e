"""Writers of Reconstruct XML series and PyReconstruct .jser files for the
tests and benchmarks: traces given in section coordinates, stored through
each section's transform as Reconstruct stores them (its forward map,
``Nform::X`` and ``Nform::Y``, written out here independently of the
reader)."""

import json
import pathlib

import numpy as np

#: A transform of each dimension, mild enough to be one-to-one over
#: [-20, 20]^2 (the Jacobian stays near the identity there).
TRANSFORMS = {
    0: ([0, 1, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0]),
    1: ([3.25, 1, 0, 0, 0, 0], [-1.75, 0, 1, 0, 0, 0]),
    2: ([0.5, 1.3, 0, 0, 0, 0], [-0.25, 0, 0.8, 0, 0, 0]),
    3: ([1.0, 0.9, -0.3, 0, 0, 0], [2.0, 0.25, 1.1, 0, 0, 0]),
    4: ([1.0, 0.9, -0.3, 0.004, 0, 0], [2.0, 0.25, 1.1, -0.003, 0, 0]),
    5: ([1.0, 0.9, -0.3, 0.004, 0.002, 0], [2.0, 0.25, 1.1, -0.003, 0.0016, 0]),
    6: ([1.0, 0.9, -0.3, 0.004, 0.002, -0.0024], [2.0, 0.25, 1.1, -0.003, 0.0016, 0.004]),
}


def forward(dim, xcoef, ycoef, points):
    """Section coordinates to transform coordinates, as Reconstruct's
    forward map of each dimension (dim 2 by the affine terms, which is what
    Reconstruct's inverse undoes)."""
    p = np.asarray(points, float)
    x, y = p[:, 0], p[:, 1]
    if dim == 0:
        return p.copy()
    if dim == 1:
        return np.column_stack([x + xcoef[0], y + ycoef[0]])
    terms = [np.ones_like(x), x, y, x * y, x * x, y * y]
    keep = 3 if dim <= 3 else dim
    return np.column_stack([sum(c * t for c, t in zip(coef[:keep], terms[:keep])) for coef in (xcoef, ycoef)])


def _points_text(points):
    return ",\n\t".join(f"{float(x)!r} {float(y)!r}" for x, y in points) + ",\n\t"


def section_xml(number, transforms, *, thickness=0.05, image=True):
    """One section file's text. ``transforms``: ``[(dim, xcoef, ycoef,
    [(name, section points, closed), ...]), ...]``; ``image`` adds an image
    with its domain outline, as Reconstruct writes every section."""
    out = ['<?xml version="1.0"?>', '<!DOCTYPE Section SYSTEM "section.dtd">', "",
           f'<Section index="{number}" thickness="{thickness!r}" alignLocked="true">']
    if image:
        out += ['<Transform dim="0"', ' xcoef=" 0 1 0 0 0 0"', ' ycoef=" 0 0 1 0 0 0">',
                '<Image mag="0.00254" contrast="1" brightness="0" red="true" green="true" blue="true"',
                f' src="image{number}.jpg" />',
                '<Contour name="domain1" hidden="false" closed="true" simplified="false" border="1 0 1" '
                'fill="1 0 1" mode="11"', ' points="0 0,\n\t511 0,\n\t511 399,\n\t0 399,\n\t"/>', "</Transform>", ""]
    for dim, xcoef, ycoef, traces in transforms:
        out += [f'<Transform dim="{dim}"', ' xcoef=" ' + " ".join(repr(float(v)) for v in xcoef) + '"',
                ' ycoef=" ' + " ".join(repr(float(v)) for v in ycoef) + '">']
        for name, pts, closed in traces:
            stored = forward(dim, xcoef, ycoef, pts)
            out += [f'<Contour name="{name}" hidden="false" closed="{str(closed).lower()}" simplified="true" '
                    'border="1 0 1" fill="1 0 1" mode="9"', f' points="{_points_text(stored)}"/>']
        out += ["</Transform>", ""]
    out.append("</Section>")
    return "\n".join(out) + "\n"


def write_series(folder, sections, *, name="cells", units="microns", thickness=0.05, middle=False):
    """A Reconstruct series in ``folder``: ``sections`` maps a section
    number to ``(transforms, thickness or None)`` as :func:`section_xml`
    takes them (None: the default). Returns the ``.ser`` path."""
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ser = folder / f"{name}.ser"
    ser.write_text('<?xml version="1.0"?>\n<!DOCTYPE Series SYSTEM "series.dtd">\n\n'
                   f'<Series index="1" viewport="0 0 0.00254" units="{units}" defaultThickness="{thickness!r}" '
                   f'zMidSection="{str(middle).lower()}">\n</Series>\n')
    for number, (transforms, own) in sections.items():
        (folder / f"{name}.{number}").write_text(section_xml(number, transforms, thickness=own or thickness))
    return ser


def circle(cx, cy, r, n=48, clockwise=False):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pts = np.column_stack([cx + r * np.cos(t), cy + r * np.sin(t)])
    return pts[::-1] if clockwise else pts


def square(x0, y0, side, clockwise=False):
    pts = np.array([[x0, y0], [x0 + side, y0], [x0 + side, y0 + side], [x0, y0 + side]], float)
    return pts[::-1] if clockwise else pts


def write_jser(path, sections, *, alignment="default", obj_attrs=None):
    """A PyReconstruct .jser: ``sections`` maps a number to ``(thickness,
    {alignment: [a, b, c, d, e, f]}, {name: [(aligned points, closed,
    negative), ...]})``; each trace is stored in the section's own
    coordinates, the inverse of its alignment's transform of the aligned
    points (PyReconstruct maps them forward)."""
    listed = [None] * (max(sections) + 1)
    for number, (thickness, tforms, contours) in sections.items():
        stored = {}
        for name, traces in contours.items():
            align = (obj_attrs or {}).get(name, {}).get("alignment", alignment)
            a, b, c, d, e, f = tforms[align]
            inv = np.linalg.inv([[a, b], [d, e]])
            stored[name] = []
            for pts, closed, negative in traces:
                own = (np.asarray(pts, float) - [c, f]) @ inv.T
                stored[name].append([own[:, 0].tolist(), own[:, 1].tolist(), [255, 0, 255], closed, negative, False,
                                     ["none", "none"], []])
        listed[number] = {"src": "", "mag": 0.00254, "thickness": thickness, "tforms": tforms, "contours": stored,
                          "flags": [], "calgrid": False, "align_locked": True}
    doc = {"sections": listed, "series": {"alignment": alignment, "obj_attrs": obj_attrs or {}}, "log": ""}
    pathlib.Path(path).write_text(json.dumps(doc))
    return path
