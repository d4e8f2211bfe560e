"""Regenerate the bundled samples: python3 sample_data/make_samples.py

* shell.json: the survey's shell, 9 sections at h = 0.125 (slice JSON), with
  the exact shape recorded in its metadata;
* masks/: a flat torus as 13 PNG masks with a slices.json manifest;
* ball.geojson: the unit ball as GeoJSON features, two of them at one z;
* three-holes.json, c4-hole.json, elliptic-hole.json: the 1D sections of
  Dyn, Levin and Muzaffar's three examples, for ``reconstruct shape2d``.
"""

import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

from reconstruct.analytic import Ball, FlatTorus, Shell  # noqa: E402
from reconstruct.slicejson import geometries_to_slice_json  # noqa: E402


def rounded(geom, quad):
    """The shape with coarser circles, so the files stay small."""
    return geom.simplify(0.0005)


def shell():
    s = Shell()
    z = [0.125 * k for k in range(9)]
    doc = geometries_to_slice_json([(v, rounded(s.section(v), 64)) for v in z], units="",
                                   metadata={"truth": {"shape": "shell"}, "pixel_size": 0.005,
                                             "description": "Dyn and Farkhi's shell between two quarter spheres"})
    with open(os.path.join(HERE, "shell.json"), "w") as f:
        json.dump(doc, f)


def masks():
    import imageio.v3 as iio

    from reconstruct import Section

    t = FlatTorus()
    folder = os.path.join(HERE, "masks")
    os.makedirs(folder, exist_ok=True)
    z = np.round(np.linspace(-0.24, 0.24, 13), 6)
    grid = t.grid(0.02)
    files = []
    for k, v in enumerate(z):
        mask = Section.from_geometry(t.section(float(v)), grid).mask
        name = f"slice_{k + 1}.png"  # natural order: slice_2 before slice_10
        iio.imwrite(os.path.join(folder, name), (mask * 255).astype(np.uint8))
        files.append({"file": name, "z": float(v)})
    manifest = {"units": "mm", "pixel_spacing": list(grid.spacing), "origin": list(grid.origin), "files": files,
                "description": "a solid torus lying flat (major radius 0.6, minor 0.25), rows along y"}
    with open(os.path.join(folder, "slices.json"), "w") as f:
        json.dump(manifest, f, indent=1)


def geojson():
    b = Ball()
    features = []
    for v in np.round(np.linspace(-0.9, 0.9, 7), 6):
        geom = rounded(b.section(float(v)), 32)
        if abs(v) < 1e-9:  # the equator in two halves: features with one z form one section
            from shapely.geometry import box

            parts = [geom.intersection(box(-2, -2, 0, 2)), geom.intersection(box(0, -2, 2, 2))]
        else:
            parts = [geom]
        for part in parts:
            features.append({"type": "Feature", "properties": {"z": float(v)},
                             "geometry": {"type": "Polygon",
                                          "coordinates": [np.round(np.asarray(part.exterior.coords), 9).tolist()]}})
    with open(os.path.join(HERE, "ball.geojson"), "w") as f:
        json.dump({"type": "FeatureCollection", "units": "cm", "features": features}, f)


def sections_1d():
    from reconstruct.analytic import shape2d
    from reconstruct.shape2d import shape_json

    n = 20
    chebyshev = np.cos((2 * np.arange(n + 1) + 1) * np.pi / (2 * (n + 1)))[::-1]
    for name, x, method, domain in (("three-holes", chebyshev, "metric-polynomial", (-1, 1)),
                                    ("c4-hole", np.linspace(-1, 1, 21), "spline", None),
                                    ("elliptic-hole", np.linspace(-1, 1, 42), "holder", None)):
        doc = shape_json(shape2d(name), x, method=method, domain=domain)
        with open(os.path.join(HERE, f"{name}.json"), "w") as f:
            json.dump(doc, f)


if __name__ == "__main__":
    shell()
    masks()
    geojson()
    sections_1d()
