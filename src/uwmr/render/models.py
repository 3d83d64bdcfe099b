"""The GPU copies of a scene's models and, per object, its pose buffers, its clip and its posed
vertices read back (the model cache of the renderer)."""

from __future__ import annotations

import numpy as np

from ..animation import object_pose
from ..errors import InputError, ParameterError
from .frame import Draw
from .meshes import GpuModel, GpuPose
from .model import load_model


class ModelCache:
    """Models loaded once and shared by path; the pose buffers of each rigged object.

    Parameters
    ----------
    ctx : moderngl.Context
    scene : Scene
        Its objects' models are loaded here (raising ``InputError`` naming ``objects[i].model``
        for a bad file in a scene file) and their clips checked (``ParameterError``).
    """

    def __init__(self, ctx, scene):
        self.ctx = ctx
        self.scene = scene
        self.models: dict = {}
        #: Per object index, the pose buffers of its rigged model (made on first use).
        self.poses: dict = {}
        self._readback = None
        for i, obj in enumerate(scene.objects):
            try:
                self.gpu_model(obj.model)
            except InputError as exc:
                if getattr(scene, "source_file", None) is None:
                    raise
                raise InputError(f"{scene.where(f'objects[{i}].model')}: {exc}") from None
            self.clip_of(i)

    def gpu_model(self, path: str) -> GpuModel:
        """The GPU copy of model ``path`` (as written in the scene), loaded once and shared."""
        if path not in self.models:
            self.models[path] = GpuModel(self.ctx, load_model(self.scene.resolve(path)))
        return self.models[path]

    def model_of(self, obj):
        """The loaded :class:`~uwmr.render.model.Model` of object ``obj`` (its parameters)."""
        return self.gpu_model(obj.model).model

    def clip_of(self, i: int, obj=None):
        """The clip index that object ``i`` plays (None: the rest pose or a static model); raises
        ParameterError naming ``objects[i].clip`` and the model's clips for one it does not have."""
        obj = obj or self.scene.objects[i]
        model = self.model_of(obj)
        where = self.scene.where(f"objects[{i}].clip")
        if model.rig is None:
            if obj.clip.strip() and obj.clip.strip().lower() != "none":
                raise ParameterError(f"{where}: {obj.clip!r} is not a clip of {model.path.name}: it has no "
                                     "animation clips")
            return None
        try:
            return model.rig.clip_index(obj.clip, where, model.path.name)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None

    def clip_time(self, i: int, t: float, obj=None) -> float:
        """Object ``i``'s time within its clip at scene time ``t`` (0 with no clip)."""
        obj = obj or self.scene.objects[i]
        rig = self.model_of(obj).rig
        return 0.0 if rig is None else rig.clip_time(self.clip_of(i, obj), t, obj.clip_speed, obj.clip_offset)

    def _pose_buffers(self, i: int, gpu: GpuModel) -> GpuPose:
        pose = self.poses.get(i)
        if pose is None or pose.gpu is not gpu:
            if pose is not None:
                pose.release()
            pose = self.poses[i] = GpuPose(self.ctx, gpu)
        return pose

    def draws(self, scene, t: float, pose_hook=None) -> list:
        """The visible objects of ``scene`` at time ``t`` with their poses (``pose_hook`` may
        change them: ``pose_hook(index, obj, pose, t) -> pose``)."""
        seed = scene.output.seed
        draws = []
        for i, o in enumerate(scene.objects):
            if not o.visible:
                continue
            gpu = self.gpu_model(o.model)
            pose = object_pose(o, t, seed, gpu.model.bounds)
            if pose_hook is not None:
                pose = pose_hook(i, o, pose, t)
            draw = Draw(gpu, pose, o)
            if gpu.rigged:
                rig = gpu.model.rig
                clip = self.clip_of(i, o)
                palette, weights = rig.pose(clip, rig.clip_time(clip, t, o.clip_speed, o.clip_offset))
                draw.skin = self._pose_buffers(i, gpu)
                draw.skin.update(palette, weights)
                draw.clip = clip
            draws.append(draw)
        return draws

    def posed_vertices(self, draw) -> list:
        """Per primitive of ``draw``, its vertices' world positions as the GPU draws them this frame
        (transform feedback of the same vertex code; the window's picking)."""
        if self._readback is None:
            from .readback import PosedReadback
            self._readback = PosedReadback(self.ctx)
        return self._readback.read(draw)

    @staticmethod
    def shadow_bounds(draws) -> tuple:
        """Centre and radius that hold every object over its whole swim (a fixed fit, no shimmer)."""
        spheres = []
        for d in draws:
            b = d.gpu.model.clip_bounds(d.clip)  # all through its clip: the fit does not change with it
            r_body = 0.5 * float(np.linalg.norm(b[1] - b[0])) * d.pose.scale
            if d.params.animation == "swim":
                c = np.asarray(d.params.position, float)
                r = r_body + float(np.linalg.norm(d.params.swim_extent))
            else:
                c = d.pose.model_matrix[:3, :3] @ ((b[0] + b[1]) / 2) + d.pose.model_matrix[:3, 3]
                r = r_body
            spheres.append((c, r))
        lo = np.min([c - r for c, r in spheres], axis=0)
        hi = np.max([c + r for c, r in spheres], axis=0)
        return (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 0.1)

    def release(self) -> None:
        for p in self.poses.values():
            p.release()
        self.poses.clear()
        if self._readback is not None:
            self._readback.release()
            self._readback = None
        for m in self.models.values():
            m.release()
        self.models.clear()
