"""The texture unit of every sampler of the frame's passes, in one place.

One unit per role, the same in every pass, so no two samplers of a program can meet on one unit
(GL 4.3 guarantees 16 fragment units: 0-15). The water and caustic passes, which bind one texture
at a time, use unit 0 of their own.
"""

from enum import IntEnum


class Unit(IntEnum):
    VIDEO = 0          # the video frame (background, analysis)
    SHADOW_MAP = 1     # the sun's depth (background, objects)
    SPECULAR = 2       # the IBL radiance with mips (objects)
    BASE = 3           # a material's textures (objects, shadow)
    METAL_ROUGH = 4
    NORMAL = 5
    FOG = 6            # the 16x8 fog colours (background, objects)
    CAUSTICS = 7       # the caustic map (objects, god rays)
    JOINTS = 8         # a rig's joint matrices (every object vertex stage)
    EMISSIVE = 9
    LAYERS = 10        # the cube faces' colour and depth (the equirect composite)
    LAYERS_DEPTH = 11
    HDR = 12           # the linear image (output)
    DEPTH = 13         # the objects' depth, or an equirect image's distances (god rays, output)
    GODRAYS = 14       # the god-ray buffer (output)
    PLAIN = 15         # the video alone, the viewer's split (output)
