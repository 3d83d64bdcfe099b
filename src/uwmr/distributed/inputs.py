"""``--ship-inputs``: the scene's files carried to the workers through Ray's object store.

Without shared storage a worker cannot read the driver's paths. The driver reads the video and the
models once into one bundle (a model with side files, ``.gltf`` and ``.obj``, brings its folder:
buffers, textures, materials), Ray stores it once, and every worker writes it to its local temp
folder the first time it needs it and renders a copy of the scene that points there.
"""

from __future__ import annotations

import copy
import hashlib
import os
import tempfile
from pathlib import Path

from ..errors import InputError
from ..scene import Scene

#: Formats whose file names other files (buffers, textures, materials) beside it.
WITH_SIDE_FILES = (".gltf", ".obj")


def _files_of(path: Path) -> dict:
    """``{relative name: bytes}`` of a file, or of its folder for a model with side files."""
    try:
        if path.suffix.lower() in WITH_SIDE_FILES:
            return {str(p.relative_to(path.parent)): p.read_bytes()
                    for p in sorted(path.parent.rglob("*")) if p.is_file()}
        return {path.name: path.read_bytes()}
    except OSError as exc:
        raise InputError(f"{path}: cannot be read to ship to the workers ({exc.strerror or exc})") from None


def bundle(scene: Scene) -> dict:
    """The scene's input files: ``{"id", "entries": [(field, key, main name)], "files": {key: {name: bytes}}}``."""
    sources = []
    if scene.video.path:
        sources.append(("video.path", Path(scene.resolve(scene.video.path))))
    for i, obj in enumerate(scene.objects):
        sources.append((f"objects[{i}].model", Path(scene.resolve(obj.model))))
    files, entries, digest = {}, [], hashlib.sha256()
    for field, path in sources:
        key = hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:16]
        if key not in files:
            files[key] = _files_of(path)
            for name, data in sorted(files[key].items()):
                digest.update(name.encode())
                digest.update(hashlib.sha256(data).digest())
        main = path.name if path.suffix.lower() not in WITH_SIDE_FILES else str(path.relative_to(path.parent))
        entries.append((field, key, main))
    return {"id": digest.hexdigest()[:16], "entries": entries, "files": files}


def materialise(scene: Scene, shipped: dict, folder=None) -> Scene:
    """A copy of ``scene`` whose inputs are the shipped files, written once per worker machine
    into ``folder`` (default: the temp folder; a worker uses its node's Ray session folder)."""
    root = Path(folder or tempfile.gettempdir()) / f"uwmr-inputs-{shipped['id']}"
    for key, files in shipped["files"].items():
        for name, data in files.items():
            target = root / key / name
            if target.is_file() and target.stat().st_size == len(data):
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.with_name(f".{target.name}.{os.getpid()}.part")
            tmp.write_bytes(data)
            os.replace(tmp, target)  # atomic: two workers on one machine may write the same file
    local = copy.deepcopy(scene)
    for field, key, main in shipped["entries"]:
        path = str(root / key / main)
        if field == "video.path":
            local.video.path = path
        else:
            local.objects[int(field[field.index("[") + 1:field.index("]")])].model = path
    return local
