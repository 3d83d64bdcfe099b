"""Models given with ``--model`` (and the window's *Add model*) stand side by side, never
overlapping in the image, whatever their proportions, orientation or clip (issue 20, item 4):
boxes of distinct colours over a grey background, each found by its colour in the still."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

sys.path.insert(0, str(Path(__file__).parent))
import gltf_factory as gf  # noqa: E402
from uwmr import api  # noqa: E402

COLOURS = {"red": (230, 20, 20), "green": (20, 210, 20), "blue": (30, 30, 240), "yellow": (230, 220, 20),
           "magenta": (220, 20, 220), "white": (255, 255, 255)}


def box_model(path, size, colour):
    """A box ``size`` (x, y, z) metres of one colour (glTF through trimesh; an OBJ is white, the
    default material)."""
    import trimesh
    mesh = trimesh.creation.box(extents=size)
    if path.suffix != ".obj":
        mat = trimesh.visual.material.PBRMaterial(baseColorFactor=[*colour, 255], metallicFactor=0.0,
                                                  roughnessFactor=1.0)
        mesh.visual = trimesh.visual.TextureVisuals(material=mat)
    mesh.export(path)
    return path


def growing_strip(path, colour, stretch=6.0):
    """A flat strip 2 m x 0.8 m whose clip stretches its right half ``stretch``-fold along X: its
    rest box is 2 m long, the box it plays in 1 + stretch m, so a layout by the rest box overlaps."""
    b = gf.Builder()
    x = np.linspace(0, 2.0, 7)
    pos = np.array([[xi, y, 0.0] for xi in x for y in (-0.4, 0.4)], np.float32)
    idx = []
    for i in range(6):
        a, bb, c, d = 2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3
        idx += [a, c, bb, bb, c, d]
    w1 = (pos[:, 0] > 1.0).astype(np.float32)
    joints = np.zeros((len(pos), 4), np.uint16)
    joints[:, 1] = 1
    weights = np.zeros((len(pos), 4), np.float32)
    weights[:, 0], weights[:, 1] = 1 - w1, w1
    b.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorFactor": [c / 255 for c in colour] + [1.0],
                                                    "metallicFactor": 0.0, "roughnessFactor": 1.0},
                           "doubleSided": True}]
    mesh = b.mesh(pos, idx, normals=np.tile([0, 0, 1.0], (len(pos), 1)), material=0,
                  extra={"JOINTS_0": b.accessor(joints), "WEIGHTS_0": b.accessor(weights)})
    b.node(root=True, name="bone0", children=[1])
    b.node(name="bone1", translation=[1.0, 0, 0])
    b.node(root=True, name="strip", mesh=mesh, skin=0)
    ibm = np.stack([np.eye(4), np.eye(4)])
    ibm[1, 0, 3] = -1.0
    b.doc["skins"] = [{"joints": [0, 1],
                       "inverseBindMatrices": b.accessor(ibm.transpose(0, 2, 1).reshape(2, 16).astype(np.float32))}]
    b.animation("grow", [(1, "scale", [0.0, 1.0, 2.0], [[1, 1, 1], [stretch, 1, 1], [1, 1, 1]], "LINEAR")])
    return b.write(path)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    root = tmp_path_factory.mktemp("placement")
    grey = root / "grey.png"
    Image.fromarray(np.full((128, 256, 3), 110, np.uint8)).save(grey)
    return {
        "root": root, "grey": grey,
        "red": box_model(root / "long.glb", (1.0, 0.25, 0.25), COLOURS["red"]),          # long along X
        "green": box_model(root / "deep.glb", (0.2, 0.3, 1.2), COLOURS["green"]),        # long along Z: turned
        "blue": box_model(root / "tall.glb", (0.3, 1.0, 0.3), COLOURS["blue"]),          # tall
        "white": box_model(root / "flat.obj", (0.9, 0.05, 0.6), COLOURS["white"]),      # flat, OBJ
        "yellow": box_model(root / "cube.glb", (0.5, 0.5, 0.5), COLOURS["yellow"]),      # a cube
        "magenta": growing_strip(root / "grow.glb", COLOURS["magenta"]),                 # grows as it plays
    }


def colour_masks(img, names):
    """Pixels of each colour: hue-wise nearest to it among ``names`` and clearly saturated; white:
    unsaturated and well above the grey background (110)."""
    rgb = img[..., :3].astype(float)
    sat = rgb.max(-1) - rgb.min(-1)
    unit = rgb / np.maximum(np.linalg.norm(rgb, axis=-1, keepdims=True), 1e-6)
    hued = [n for n in names if n != "white"]
    protos = np.array([COLOURS[n] for n in hued], float)
    protos /= np.linalg.norm(protos, axis=1, keepdims=True)
    best = np.argmax(unit @ protos.T, -1)
    masks = {n: (best == k) & (sat > 40) for k, n in enumerate(hued)}
    if "white" in names:
        masks["white"] = (sat < 25) & (rgb.min(-1) > 150)
    return masks


# The growing strip first and in the middle of its row: it grows to the right, into the next model,
# so a layout by its rest box would overlap (last in a row, nothing is there to overlap).
@pytest.mark.parametrize("names", [("magenta", "red"), ("green", "white", "blue"),
                                   ("red", "green", "magenta", "blue", "yellow")])
def test_models_given_with_model_do_not_overlap_in_the_still(ctx, models, names, tmp_path):
    scene = api.build_scene(video=str(models["grey"]), models=[models[n] for n in names], size="320x180",
                            overrides=['lighting.mode="mr360"', "lighting.shadows=false", "lighting.itm=false",
                                       "camera_match.mode=off"])  # the silhouettes as drawn
    times = (0.0, 0.5, 1.0)  # the strip at rest, half and fully grown
    spans = {n: [np.inf, -np.inf] for n in names}
    for t in times:
        img = api.render_still(scene, tmp_path / f"s{len(names)}_{t}.png", t=t, ctx=ctx)
        masks = colour_masks(img, names)
        for n, m in masks.items():
            cols = np.nonzero(m.any(0))[0]
            assert m.sum() > 20, (n, t)
            # Each model whole in the view, not cut by its edges.
            assert cols.min() > 0 and cols.max() < img.shape[1] - 1, (n, t)
            spans[n] = [min(spans[n][0], cols.min()), max(spans[n][1], cols.max())]
    # Left to right in the order given, each column span (over all times) clear of the next one's.
    order = sorted(names, key=lambda n: spans[n][0])
    assert order == list(names), spans
    for a, b in zip(order, order[1:]):
        assert spans[a][1] + 2 < spans[b][0], (a, b, spans)


def test_neighbours_are_one_gap_apart_on_the_image(models):
    """Side by side, each box starts exactly ``GAP`` m (as seen from the row's distance) right of
    the previous one's widest corner, in tan-space (x / depth), for boxes long, deep, tall, flat
    and growing, and for a row pushed back to fit the view."""
    from uwmr.model import load_model
    from uwmr.placement import GAP, arrange, object_box
    from uwmr.render.camera import scene_camera
    from uwmr.scene import ObjectParams
    names = ["red", "green", "magenta", "blue", "white", "yellow"]
    loaded = [load_model(models[n]) for n in names]
    scene = api.build_scene(video=str(models["grey"]), size="320x180")
    cam = scene_camera(scene.camera, 320 / 180)
    for distance, count in ((2.0, 3), (2.0, 6), (3.5, 2)):
        objs = [ObjectParams(model=str(models[n])) for n in names[:count]]
        arrange(objs, loaded[:count], cam, distance=distance)
        spans = []
        for o, m in zip(objs, loaded[:count]):
            box = object_box(o, m) + np.asarray(o.position, float) - np.asarray(cam.position, float)
            s = (box @ cam.right) / (box @ cam.forward)
            spans.append((s.min(), s.max()))
        gaps = [b[0] - a[1] for a, b in zip(spans, spans[1:])]
        # positions are rounded to 0.1 mm
        np.testing.assert_allclose(gaps, GAP / distance, rtol=2e-3, err_msg=f"{distance} m, {count} models")


def test_positions_given_with_set_stay(models):
    scene = api.build_scene(video=str(models["grey"]), models=[models["red"], models["green"]],
                            overrides=["objects.0.position=[1.0, 0.5, -3.0]"])
    assert scene.objects[0].position == [1.0, 0.5, -3.0]
    assert scene.objects[1].position != [0.0, 0.0, 0.0]


def test_add_model_in_the_window_places_beside_what_is_in_view(ctx, models):
    from uwmr.placement import image_right_edge
    from uwmr.viewer.state import ViewerState
    scene = api.build_scene(video=str(models["grey"]), size="320x180")
    scene.objects = []
    state = ViewerState(ctx, scene)
    try:
        for n in ("red", "green", "blue"):
            assert state.add_model(models[n])
        objs = state.scene.objects
        cam = state.camera()
        edges = []
        for k in range(3):
            m = [state.renderer.model_of(objs[k])]
            lo = -image_right_edge([objs[k]], m, _mirrored(cam))  # the box's left edge on the image
            edges.append((lo, image_right_edge([objs[k]], m, cam)))
        for (_, right), (left, _) in zip(edges, edges[1:]):
            assert right < left, edges
    finally:
        state.release()


def _mirrored(cam):
    """The camera with its right vector flipped: the left edge of a box as a right edge."""
    class Mirror:
        forward, up, position = cam.forward, cam.up, cam.position
        right = -np.asarray(cam.right)
    return Mirror
