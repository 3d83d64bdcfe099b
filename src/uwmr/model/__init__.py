"""Models as data (numpy, no GL): meshes, glTF PBR materials, and for glTF 2.0 the node hierarchy,
skins, clips and their sampling; loaded from glTF/GLB (pygltflib) and OBJ/PLY/STL/OFF (trimesh).

The renderer (``uwmr.render``) imports this package; nothing here imports the renderer.
"""

from .load import MODEL_EXTENSIONS, load_model
from .mesh import Material, Model, Primitive, compute_tangents

__all__ = ["MODEL_EXTENSIONS", "Material", "Model", "Primitive", "compute_tangents", "load_model"]
