"""OpenGL contexts: headless EGL by default, the current window's context for the viewer."""

from __future__ import annotations

import moderngl

from ..errors import GLUnavailableError

REQUIRED_GL = 430
INSTALL_HINT = ("install Mesa's EGL and OpenGL drivers (Debian/Ubuntu: "
                "sudo apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) or a GPU driver")


def create_context(window: bool = False) -> moderngl.Context:
    """Create an OpenGL 4.3+ core context.

    Parameters
    ----------
    window : bool
        Attach to the context current in this thread (the viewer's GLFW window) instead of
        creating a headless EGL one.

    Raises
    ------
    GLUnavailableError
        When no OpenGL 4.3 context can be had, naming what to install.
    """
    try:
        if window:
            ctx = moderngl.create_context(require=REQUIRED_GL)
        else:
            ctx = moderngl.create_standalone_context(backend="egl", require=REQUIRED_GL)
    except Exception as exc:  # moderngl/glcontext raise bare Exceptions for a missing driver
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise GLUnavailableError(f"no OpenGL {REQUIRED_GL // 100}.{REQUIRED_GL // 10 % 10} context "
                                 f"({reason}); {INSTALL_HINT}") from None
    return ctx


def renderer_name(ctx: moderngl.Context) -> str:
    """The GL renderer string, e.g. 'llvmpipe (LLVM 15.0.6, 256 bits)'."""
    return ctx.info.get("GL_RENDERER", "unknown")
