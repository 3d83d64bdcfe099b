"""Generated glTF 2.0 files with known answers, for the loader, sampling and skinning tests.

Each ``make_*`` function returns ``(document dict, truth)``, where ``truth(t)`` gives the posed
model-space positions of every primitive at clip time ``t`` computed from first principles (the
specification's formulas written out for that file), independent of :mod:`uwmr.model`.
:class:`Builder` packs arrays into one buffer and writes .gltf (data: URI) or .glb files.
"""

from __future__ import annotations

import base64
import json
import math
import struct
from pathlib import Path

import numpy as np

_COMPONENT = {np.dtype(np.int8): 5120, np.dtype(np.uint8): 5121, np.dtype(np.int16): 5122,
              np.dtype(np.uint16): 5123, np.dtype(np.uint32): 5125, np.dtype(np.float32): 5126}
_TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}


class Builder:
    """Accumulates a glTF document and its single binary buffer."""

    def __init__(self):
        self.doc = {"asset": {"version": "2.0", "generator": "uwmr tests"}, "buffers": [],
                    "bufferViews": [], "accessors": [], "nodes": [], "meshes": [], "scenes": [{"nodes": []}],
                    "scene": 0}
        self.blob = bytearray()

    def accessor(self, array, normalized: bool = False, minmax: bool = False) -> int:
        a = np.ascontiguousarray(array)
        comps = 1 if a.ndim == 1 else a.shape[1]
        while len(self.blob) % 4:
            self.blob.append(0)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": a.nbytes})
        self.blob += a.tobytes()
        acc = {"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": _COMPONENT[a.dtype],
               "count": int(a.shape[0]), "type": _TYPE[comps]}
        if normalized:
            acc["normalized"] = True
        if minmax:
            flat = a.reshape(len(a), -1)
            acc["min"], acc["max"] = flat.min(0).tolist(), flat.max(0).tolist()
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def overwrite(self, index: int, array) -> None:
        """Replace the bytes of accessor ``index`` with ``array`` (same size): damaged files."""
        view = self.doc["bufferViews"][self.doc["accessors"][index]["bufferView"]]
        data = np.ascontiguousarray(array).tobytes()
        assert len(data) == view["byteLength"], (len(data), view["byteLength"])
        self.blob[view["byteOffset"]:view["byteOffset"] + len(data)] = data

    def node(self, root: bool = False, **fields) -> int:
        self.doc["nodes"].append(fields)
        i = len(self.doc["nodes"]) - 1
        if root:
            self.doc["scenes"][0]["nodes"].append(i)
        return i

    def mesh(self, positions, indices, normals=None, extra=None, targets=None, weights=None,
             material=None) -> int:
        attrs = {"POSITION": self.accessor(np.asarray(positions, np.float32), minmax=True)}
        if normals is not None:
            attrs["NORMAL"] = self.accessor(np.asarray(normals, np.float32))
        attrs.update(extra or {})
        prim = {"attributes": attrs, "indices": self.accessor(np.asarray(indices, np.uint16))}
        if targets:
            prim["targets"] = [{"POSITION": self.accessor(np.asarray(t, np.float32), minmax=True)}
                               for t in targets]
        if material is not None:
            prim["material"] = material
        mesh = {"primitives": [prim]}
        if weights is not None:
            mesh["weights"] = list(weights)
        self.doc["meshes"].append(mesh)
        return len(self.doc["meshes"]) - 1

    def animation(self, name: str, channels) -> None:
        """``channels``: (node, path, times, values, interpolation) with values (k, n) or, for
        CUBICSPLINE, (k, 3, n)."""
        anim = {"name": name, "channels": [], "samplers": []}
        for node, path, times, values, interp in channels:
            v = np.asarray(values, np.float32)
            anim["samplers"].append({"input": self.accessor(np.asarray(times, np.float32), minmax=True),
                                     "output": self.accessor(v.reshape(-1, v.shape[-1]) if path != "weights"
                                                             else v.reshape(-1)),
                                     "interpolation": interp})
            anim["channels"].append({"sampler": len(anim["samplers"]) - 1,
                                     "target": {"node": node, "path": path}})
        self.doc.setdefault("animations", []).append(anim)

    def write(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        doc = json.loads(json.dumps(self.doc))
        blob = bytes(self.blob) + b"\0" * (-len(self.blob) % 4)
        if path.suffix == ".glb":
            doc["buffers"] = [{"byteLength": len(blob)}]
            js = json.dumps(doc).encode()
            js += b" " * (-len(js) % 4)
            body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(blob), 0x004E4942) + blob
            path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
        else:
            doc["buffers"] = [{"byteLength": len(blob),
                               "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}]
            path.write_text(json.dumps(doc))
        return path


def quat_z(deg: float) -> list:
    a = math.radians(deg) / 2
    return [0.0, 0.0, math.sin(a), math.cos(a)]


def rot_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def strip(n: int = 8, length: float = 2.0):
    """A flat strip along +X from 0 to ``length``: (positions (2n+2, 3), triangle indices)."""
    x = np.linspace(0, length, n + 1)
    pos = np.array([[xi, y, 0.0] for xi in x for y in (-0.1, 0.1)], np.float32)
    idx = []
    for i in range(n):
        a, b, c, d = 2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3
        idx += [a, c, b, b, c, d]
    return pos, np.array(idx, np.uint16)


def make_two_bone(joint_dtype=np.uint8, extra_set: bool = False):
    """A strip skinned to two bones (the second at x = 1, a child of the first); the clip turns the
    second bone about +Z from 0° to 90° (LINEAR, slerp) over 1 s. With ``extra_set`` the weights
    come in two sets (JOINTS_1/WEIGHTS_1) with small extra influences on a third, idle joint,
    so that only the four largest are kept."""
    b = Builder()
    pos, idx = strip()
    x = pos[:, 0].astype(np.float64)
    w1 = np.clip(x - 0.75, 0.0, 0.5) / 0.5          # 0 before x = 0.75, 1 after x = 1.25
    j0 = np.zeros((len(pos), 4))
    j0[:, 1] = 1
    w0 = np.zeros((len(pos), 4))
    w0[:, 0], w0[:, 1] = 1 - w1, w1
    extra = {}
    if extra_set:
        # Tiny weights on joint 2 in four more slots: the largest four are the two real ones and
        # two tiny ones, which renormalise to almost nothing.
        w0 *= 0.96
        w0[:, 2] = w0[:, 3] = 0.01
        j0[:, 2] = j0[:, 3] = 2
        j1 = np.full((len(pos), 4), 2)
        w1s = np.full((len(pos), 4), 0.005)
        extra["JOINTS_1"] = b.accessor(j1.astype(joint_dtype))
        extra["WEIGHTS_1"] = b.accessor(w1s.astype(np.float32))
    extra["JOINTS_0"] = b.accessor(j0.astype(joint_dtype))
    if joint_dtype == np.uint8:  # normalised unsigned-byte weights, the other accepted encoding
        wq = np.rint(w0 * 255).astype(np.uint8)
        extra["WEIGHTS_0"] = b.accessor(wq, normalized=True)
        w_used = wq / 255.0
    else:
        extra["WEIGHTS_0"] = b.accessor(w0.astype(np.float32))
        w_used = w0.astype(np.float32).astype(np.float64)
    if extra_set:
        allw = np.concatenate([w_used, np.full((len(pos), 4), 0.005)], axis=1)
        allj = np.concatenate([j0, np.full((len(pos), 4), 2)], axis=1)
        order = np.argsort(-allw, axis=1, kind="stable")[:, :4]
        w_used = np.take_along_axis(allw, order, axis=1)
        j_used = np.take_along_axis(allj, order, axis=1)
    else:
        j_used = j0
    w_used = w_used / w_used.sum(axis=1, keepdims=True)
    mesh = b.mesh(pos, idx, normals=np.tile([0, 0, 1.0], (len(pos), 1)), extra=extra)
    bone0 = b.node(root=True, name="bone0", children=[1, 2])
    b.node(name="bone1", translation=[1.0, 0, 0])
    b.node(name="idle", translation=[0.0, 5.0, 0])
    b.node(root=True, name="strip", mesh=mesh, skin=0)
    ibm = np.stack([np.eye(4), np.eye(4), np.eye(4)])
    ibm[1, 0, 3] = -1.0
    ibm[2, 1, 3] = -5.0
    b.doc["skins"] = [{"joints": [bone0, 1, 2],
                       "inverseBindMatrices": b.accessor(ibm.transpose(0, 2, 1).reshape(3, 16).astype(np.float32))}]
    b.animation("bend", [(1, "rotation", [0.0, 1.0], [quat_z(0), quat_z(90)], "LINEAR")])

    def truth(t):
        angle = 90.0 * min(max(t, 0.0), 1.0)  # slerp of a rotation about one axis is linear in angle
        m0 = np.eye(4)
        m1 = np.eye(4)
        m1[:3, :3] = rot_z(angle)
        m1[:3, 3] = [1.0, 0, 0]
        m1 = m1 @ np.array([[1, 0, 0, -1.0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
        mats = [m0, m1, np.eye(4)]
        p = np.concatenate([pos, np.ones((len(pos), 1))], axis=1)
        out = np.zeros((len(pos), 3))
        for i in range(4):
            for j in range(3):
                sel = j_used[:, i] == j
                out[sel] += w_used[sel, i, None] * (p[sel] @ mats[j].T)[:, :3]
        return [out]

    return b, truth


def cube():
    """A unit cube as 24 vertices (4 per face) and 12 triangles."""
    pos, idx = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [(a) for a in range(3) if a != axis]
            corners = []
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = [0.0, 0.0, 0.0]
                p[axis], p[u], p[v] = 0.5 * sign, 0.5 * du, 0.5 * dv
                corners.append(p)
            base = len(pos)
            pos += corners
            idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    return np.array(pos, np.float32), np.array(idx, np.uint16)


def make_morph_cube():
    """A cube with two morph targets: the top face up by 1, the +X face out by 0.5. Default weights
    (0.5, 0); the clip animates them LINEAR from (0, 0) at t = 0 to (1, 0.5) at t = 2."""
    b = Builder()
    pos, idx = cube()
    d0 = np.where(pos[:, 1:2] > 0.4, [[0, 1.0, 0]], 0.0).astype(np.float32)
    d1 = np.where(pos[:, 0:1] > 0.4, [[0.5, 0, 0]], 0.0).astype(np.float32)
    mesh = b.mesh(pos, idx, targets=[d0, d1], weights=[0.5, 0.0])
    b.node(root=True, name="cube", mesh=mesh)
    b.animation("grow", [(0, "weights", [0.0, 2.0], [[0.0, 0.0], [1.0, 0.5]], "LINEAR")])

    def truth(t):
        s = min(max(t / 2.0, 0.0), 1.0)
        return [pos + s * 1.0 * d0 + s * 0.5 * d1]

    def rest():
        return [pos + 0.5 * d0]

    return b, truth, rest


def make_step_cubic():
    """A rigid triangle whose node moves by a STEP translation and a CUBICSPLINE rotation.

    Translation STEP: x = 0 for t < 1, 2 for 1 <= t < 2, 5 after. Rotation about +Z by a CUBICSPLINE
    on the quaternion: keys (t=0: 0°, t=1: 60°) with zero tangents: the quaternion follows the
    smoothstep between them and is normalised, which for a rotation about one axis is the rotation
    by the angle whose (sin, cos) of the half angle are the normalised blend."""
    b = Builder()
    pos = np.array([[0, 0, 0], [0.5, 0, 0], [0, 0.3, 0]], np.float32)
    mesh = b.mesh(pos, [0, 1, 2])
    b.node(root=True, name="tri", mesh=mesh)
    q0, q1 = np.array(quat_z(0)), np.array(quat_z(60))
    zero = np.zeros(4)
    cubic = np.stack([np.stack([zero, q0, zero]), np.stack([zero, q1, zero])])
    b.animation("move", [(0, "translation", [0.0, 1.0, 2.0], [[0, 0, 0], [2.0, 0, 0], [5.0, 0, 0]], "STEP"),
                         (0, "rotation", [0.0, 1.0], cubic, "CUBICSPLINE")])

    def truth(t):
        x = 0.0 if t < 1 else (2.0 if t < 2 else 5.0)
        s = min(max(t, 0.0), 1.0)
        h = 3 * s * s - 2 * s ** 3
        q = (1 - h) * q0 + h * q1
        q /= np.linalg.norm(q)
        angle = 2 * math.degrees(math.atan2(q[2], q[3]))
        return [pos @ rot_z(angle).T + [x, 0, 0]]

    return b, truth


def make_two_skins():
    """Two strips, each skinned by its own skin over its own pair of bones; one clip turns the
    second bone of the first skin by +90° and of the second skin by −45° about +Z over 1 s."""
    b = Builder()
    pos, idx = strip(4, 2.0)
    x = pos[:, 0].astype(np.float64)
    w1 = (x > 1.0).astype(np.float64)
    joints = np.stack([np.zeros_like(x), np.ones_like(x), np.zeros_like(x), np.zeros_like(x)], 1)
    weights = np.stack([1 - w1, w1, np.zeros_like(x), np.zeros_like(x)], 1)
    meshes = []
    for _ in range(2):
        meshes.append(b.mesh(pos, idx, extra={"JOINTS_0": b.accessor(joints.astype(np.uint16)),
                                              "WEIGHTS_0": b.accessor(weights.astype(np.float32))}))
    # skin 0: nodes 0 (root) and 1; skin 1: nodes 2 (root, at y = 1) and 3
    b.node(root=True, name="a0", children=[1])
    b.node(name="a1", translation=[1.0, 0, 0])
    b.node(root=True, name="b0", translation=[0, 1.0, 0], children=[3])
    b.node(name="b1", translation=[1.0, 0, 0])
    b.node(root=True, name="stripA", mesh=meshes[0], skin=0)
    b.node(root=True, name="stripB", mesh=meshes[1], skin=1)
    ibm1 = np.eye(4)
    ibm1[0, 3] = -1.0
    # Skin B's bind space has its root bone at the origin, so the posed strip is lifted by 1.
    ibm_b0 = np.eye(4)
    ibm_b1 = ibm1
    def pack(ms):
        return b.accessor(np.stack(ms).transpose(0, 2, 1).reshape(len(ms), 16).astype(np.float32))

    b.doc["skins"] = [{"joints": [0, 1], "inverseBindMatrices": pack([np.eye(4), ibm1])},
                      {"joints": [2, 3], "inverseBindMatrices": pack([ibm_b0, ibm_b1])}]
    b.animation("wave", [(1, "rotation", [0.0, 1.0], [quat_z(0), quat_z(90)], "LINEAR"),
                         (3, "rotation", [0.0, 1.0], [quat_z(0), quat_z(-45)], "LINEAR")])

    def truth(t):
        s = min(max(t, 0.0), 1.0)
        out = []
        for angle, lift in ((90.0 * s, 0.0), (-45.0 * s, 1.0)):
            # Both strips lie at y = 0 in bind space; skin B's root bone stands at y = 1.
            bent = (pos - [1.0, 0, 0]) @ rot_z(angle).T + [1.0, lift, 0]
            straight = pos + [0, lift, 0]
            out.append(np.where(w1[:, None] > 0.5, bent, straight))
        return out

    return b, truth


def make_scaled_hierarchy():
    """A parent with non-uniform scale (2, 1, 0.5) and a 30° turn about +Y, its child carrying a
    rigid triangle mesh, rotated by the clip about +Z from 0° to 90° over 1 s."""
    b = Builder()
    pos = np.array([[0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]], np.float32)
    mesh = b.mesh(pos, [0, 1, 2, 0, 2, 3])
    a = math.radians(30) / 2
    b.node(root=True, name="parent", scale=[2.0, 1.0, 0.5], rotation=[0.0, math.sin(a), 0.0, math.cos(a)],
           translation=[0.0, 1.0, 0.0], children=[1])
    b.node(name="child", translation=[1.0, 0, 0], mesh=mesh)
    b.animation("turn", [(1, "rotation", [0.0, 1.0], [quat_z(0), quat_z(90)], "LINEAR")])

    def truth(t):
        s = min(max(t, 0.0), 1.0)
        c, sn = math.cos(math.radians(30)), math.sin(math.radians(30))
        parent = np.eye(4)
        parent[:3, :3] = np.array([[c, 0, sn], [0, 1, 0], [-sn, 0, c]]) @ np.diag([2.0, 1.0, 0.5])
        parent[:3, 3] = [0, 1.0, 0]
        child = np.eye(4)
        child[:3, :3] = rot_z(90.0 * s)
        child[:3, 3] = [1.0, 0, 0]
        m = parent @ child
        return [pos @ m[:3, :3].T + m[:3, 3]]

    return b, truth


def make_long_chain(joints: int = 300):
    """A strip along +X bound to a chain of ``joints`` bones (more than the 256 a uniform array
    would hold), vertex k on bone k; the clip turns every bone by 0.3° about +Z over 1 s, so the
    strip curls. Truth: bone k's global transform is the product of k turns and unit steps."""
    b = Builder()
    n = joints - 1
    pos, idx = strip(n, float(n) * 0.01)
    x = pos[:, 0].astype(np.float64)
    seg = np.rint(x / 0.01).astype(int)
    jw = np.zeros((len(pos), 4))
    jw[:, 0] = seg
    ww = np.zeros((len(pos), 4))
    ww[:, 0] = 1.0
    mesh = b.mesh(pos, idx, extra={"JOINTS_0": b.accessor(jw.astype(np.uint16)),
                                   "WEIGHTS_0": b.accessor(ww.astype(np.float32))})
    for k in range(joints):
        fields = {"name": f"j{k}", "translation": [0.0 if k == 0 else 0.01, 0.0, 0.0]}
        if k + 1 < joints:
            fields["children"] = [k + 1]
        b.node(root=(k == 0), **fields)
    b.node(root=True, name="strip", mesh=mesh, skin=0)
    ibm = np.tile(np.eye(4), (joints, 1, 1))
    ibm[:, 0, 3] = -0.01 * np.arange(joints)
    b.doc["skins"] = [{"joints": list(range(joints)),
                       "inverseBindMatrices": b.accessor(ibm.transpose(0, 2, 1).reshape(joints, 16).astype(np.float32))}]
    b.animation("curl", [(k, "rotation", [0.0, 1.0], [quat_z(0), quat_z(0.3)], "LINEAR") for k in range(joints)])

    def truth(t):
        a = math.radians(0.3 * min(max(t, 0.0), 1.0))
        # Bone k is turned by (k + 1)·a in all and stands at the end of k steps of 0.01, step i
        # turned by i·a (its parent's turn); the vertex sits at (x − 0.01 k, y) in the bone's frame.
        steps = 0.01 * np.stack([np.cos(a * np.arange(1, joints)), np.sin(a * np.arange(1, joints))], 1)
        origins = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)])
        turn = a * (seg + 1)
        local = pos[:, :2] - np.stack([0.01 * seg, 0 * seg], 1)
        c, s_ = np.cos(turn), np.sin(turn)
        xy = origins[seg] + np.stack([c * local[:, 0] - s_ * local[:, 1], s_ * local[:, 0] + c * local[:, 1]], 1)
        return [np.concatenate([xy, pos[:, 2:3]], axis=1)]

    return b, truth
