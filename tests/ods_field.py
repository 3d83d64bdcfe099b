"""A field of small spheres at known places around a stereo 360° camera, and what each eye shows of
them (issue 25): shared by tests/test_ods.py and scripts/make_ods_figure.py.

Each sphere's radius grows with its distance (its angular radius is its row's), so it covers the
same solid angle wherever it is; the lighting is the naive mode's constant ambient over a black
source, so a pixel's linear value over a sphere's full value is its coverage, and centroids and
areas are measured to a fraction of a pixel.
"""

from __future__ import annotations

import math

import numpy as np
from PIL import Image

from uwmr.analysis.color import srgb_to_linear
from uwmr.analysis.equirect import equirect_directions
from uwmr.render.camera import Camera
from uwmr.scene import ObjectParams, scene_from_dict

#: Rows of spheres (elevation, first azimuth, azimuth step, angular radius), deg: every 15° of
#: azimuth (the cube seams at ±45° and ±135° among them) from -45° to 45°; at ±60° every 30°, the
#: two rows offset by 15° (together every 15° again); inside the pole fade (camera.ods_fade's
#: default starts at 60°) fewer and larger, as the image stretches and the disparity shrinks there.
ROWS = tuple((el, -180, 15, 2.5) for el in (-45, -30, -15, 0, 15, 30, 45)) + (
    (60, -180, 30, 2.5), (-60, -165, 30, 2.5), (70, -180, 45, 3.0), (-70, -157.5, 45, 3.0), (80, -135, 90, 4.0))
DISTANCES = (1.0, 2.0, 4.0)
COLOR = (250, 250, 250, 255)


def direction(az, el) -> np.ndarray:
    a, e = np.radians(az), np.radians(el)
    return np.array([np.sin(a) * np.cos(e), np.sin(e), -np.cos(a) * np.cos(e)])


def placements() -> list:
    """(azimuth, elevation, distance, angular radius (rad)) of every sphere; the distances cycle
    along each row and column, so each distance is at every kind of place (face centres, seams,
    corners)."""
    return [(a0 + i * step, el, DISTANCES[(i + j) % len(DISTANCES)], math.radians(rad))
            for j, (el, a0, step, rad) in enumerate(ROWS) for i in range(round(360 / step))]


def solid_angle(places) -> np.ndarray:
    """The solid angle (sr) of each sphere seen from its centre's distance: 2π(1 − cos ρ)."""
    return np.array([2 * np.pi * (1 - np.cos(p[3])) for p in places])


def field_model(path, places, subdivisions: int = 3):
    """One glTF model of all the spheres (one draw), in world coordinates (placed at the origin)."""
    import trimesh
    unit = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    v, f = np.asarray(unit.vertices), np.asarray(unit.faces)
    # Each sphere turned as the camera looking at it (its polygon outline the same everywhere).
    verts = np.concatenate([(v @ Camera(az, el).view()[:3, :3]) * (dist * math.sin(rho)) + direction(az, el) * dist
                            for az, el, dist, rho in places])
    faces = np.concatenate([f + k * len(v) for k in range(len(places))])
    mesh = trimesh.Trimesh(verts, faces, process=False)
    mesh.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=list(COLOR), metallicFactor=0.0, roughnessFactor=1.0))
    mesh.export(path)
    return path


def field_scene(tmp_path, width: int, places=None, stereo: str = "top-bottom", **camera):
    """The sphere field as a ``width``-px-wide equirect ``stereo`` still over a black source."""
    places = placements() if places is None else places
    Image.fromarray(np.zeros((64, 128, 3), np.uint8)).save(tmp_path / "black.png")
    height = {"top-bottom": width, "left-right": width // 4, "mono": width // 2}[stereo]
    scene = scene_from_dict({"video": {"path": "black.png"},
                             "lighting": {"mode": "naive", "naive_ambient": 1.0, "itm": False, "shadows": False},
                             "camera_match": {"mode": "off"},
                             "output": {"width": width, "height": height},
                             "camera": {"projection": "equirect", "stereo": stereo, **camera}}, base_dir=tmp_path)
    if places:
        model = field_model(tmp_path / "field.glb", places)
        scene.objects = [ObjectParams(model=str(model), position=[0.0, 0.0, 0.0])]
    return scene


def eyes(img: np.ndarray, stereo: str = "top-bottom") -> list:
    """The left and right eye of a packed still (left on top / on the left), linear, (h, w)."""
    lin = srgb_to_linear(img[..., :3].astype(np.float64) / 255.0).mean(-1)
    h, w = lin.shape
    if stereo == "top-bottom":
        return [lin[: h // 2], lin[h // 2:]]
    return [lin[:, : w // 2], lin[:, w // 2:]]


def measure(eye: np.ndarray, places, full: float, shifts=None) -> np.ndarray:
    """Per sphere, (centroid azimuth offset from its own azimuth (rad), solid angle (sr)) in one
    eye (linear, black elsewhere); ``full`` is a fully covered pixel's value. Each sphere's pixels
    are those within its angular radius + 1° of its direction turned by ``shifts`` (rad of
    azimuth, per sphere: where this eye should see it; None: 0)."""
    h, w = eye.shape
    d = equirect_directions(w, h)
    az_px = 2 * np.pi * ((np.arange(w) + 0.5) / w - 0.5)
    el_px = np.pi * (0.5 - (np.arange(h) + 0.5) / h)
    pixel_sr = (2 * np.pi / w) * (np.pi / h) * np.cos(el_px)
    cover = np.clip(eye / full, 0.0, 1.0)
    shifts = np.zeros(len(places)) if shifts is None else shifts
    out = []
    for (a0, e0, _, rho), shift in zip(places, shifts):
        reach = rho + math.radians(1.0)
        rows = np.nonzero(np.abs(el_px - math.radians(e0)) < reach)[0]
        centre = math.radians(a0) + shift
        dphi_all = (az_px - centre + np.pi) % (2 * np.pi) - np.pi
        half = min(np.pi, reach / max(math.cos(abs(math.radians(e0)) + reach), 1e-3))
        cols = np.nonzero(np.abs(dphi_all) < half)[0]
        win = d[np.ix_(rows, cols)]
        inside = win @ direction(math.degrees(centre), e0) > math.cos(reach)
        wgt = (cover[np.ix_(rows, cols)] * pixel_sr[rows, None]) * inside
        dphi = dphi_all[cols][None, :] + shift
        out.append((float((wgt * dphi).sum() / wgt.sum()), float(wgt.sum())))
    return np.array(out)
