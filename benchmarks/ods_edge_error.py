"""How far a straight edge between two ODS-moved vertices is from where omni-directional stereo
puts the points between them (issue 25): the vertex stage moves each vertex p to p − e(p)
(render/ods.py) and the rasteriser draws the edge straight in each cube face, while the true image
of the edge's midpoint is mid − e(mid). The error is the angle between that point's direction and
the plane through the camera and the drawn edge, over every edge of a model placed at a few
distances and elevations (the left eye; the right is its mirror).

    PYTHONPATH=src python benchmarks/ods_edge_error.py [MODEL] [--length M] [--ipd M]

A pixel of a 3840-px-wide equirect eye is 0.094°.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from uwmr.model.load import load_model
from uwmr.render.ods import Ods, ods_eye

DISTANCES = (0.5, 1.0, 2.0)
ELEVATIONS = (0.0, 30.0, 45.0, 60.0, 70.0, 80.0)
AZIMUTHS = (0.0, 45.0)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def edge_errors(vertices, edges, centre, ods: Ods) -> np.ndarray:
    """Per edge, the angle (deg) from the true image of its midpoint to the drawn straight edge."""
    p = vertices + centre
    a, b = p[edges[:, 0]], p[edges[:, 1]]
    mid = (a + b) / 2
    true = unit(mid - ods_eye(mid, ods))
    n = np.cross(a - ods_eye(a, ods), b - ods_eye(b, ods))
    ok = np.linalg.norm(n, axis=1) > 1e-12
    return np.degrees(np.arcsin(np.abs((unit(n[ok]) * true[ok]).sum(1))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", nargs="?", default="src/uwmr/assets/quaternius/BlueTang.glb")
    ap.add_argument("--length", type=float, default=0.5, help="the model scaled to this length (m)")
    ap.add_argument("--ipd", type=float, default=0.064, help="camera.ipd (m)")
    args = ap.parse_args()
    model = load_model(args.model)
    ods = Ods(-args.ipd / 2)
    worst: dict = {}
    for prim in model.primitives:
        v = np.asarray(prim.positions, float)
        v = (v - v.mean(0)) / np.ptp(v, axis=0).max() * args.length
        tri = np.asarray(prim.indices).reshape(-1, 3)
        edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
        for dist in DISTANCES:
            for el in ELEVATIONS:
                for az in AZIMUTHS:
                    a, e = math.radians(az), math.radians(el)
                    c = dist * np.array([math.sin(a) * math.cos(e), math.sin(e), -math.cos(a) * math.cos(e)])
                    err = edge_errors(v, edges, c, ods)
                    worst[dist, el] = max(worst.get((dist, el), 0.0), float(err.max()))
    print(f"{args.model}, {args.length} m long, ipd {args.ipd} m: worst edge error (deg)")
    print("distance (m) | " + " | ".join(f"{el:.0f}°" for el in ELEVATIONS))
    for dist in DISTANCES:
        print(f"{dist:.1f} | " + " | ".join(f"{worst[dist, el]:.3f}" for el in ELEVATIONS))


if __name__ == "__main__":
    main()
