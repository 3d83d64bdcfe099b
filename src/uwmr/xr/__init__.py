"""The scene in a headset through OpenXR (``uwmr xr``): the runtime and its session
(:mod:`.runtime`, :mod:`.session`), the OpenGL binding (:mod:`.bindings`), the swapchain
(:mod:`.swapchain`), the eyes (:mod:`.views`, :mod:`.eyes`), the display clock (:mod:`.clock`),
controllers (:mod:`.actions`, :mod:`.interaction`) and recording (:mod:`.record`).

pyopenxr is imported only when a session starts, so ``import uwmr.xr`` works without it.
"""
