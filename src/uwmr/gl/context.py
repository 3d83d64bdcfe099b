"""OpenGL contexts: headless EGL by default, the current window's context for the viewer.

When no context can be had, :func:`create_context` raises one :class:`GLUnavailableError` line:
``no OpenGL 4.3 context (<why>); install Mesa's EGL and OpenGL drivers (Debian/Ubuntu: sudo apt-get
install libegl1 libegl-mesa0 libgl1-mesa-dri) or a GPU driver``, where <why> is the first line of the
driver's error, or "the driver offers only OpenGL X.Y" for an old one. A GL error during a render
(a lost context) is turned into one line by :func:`gl_errors`.
"""

from __future__ import annotations

import re
from contextlib import contextmanager

import moderngl

from ..errors import GLUnavailableError

REQUIRED_GL = 430
INSTALL_HINT = ("install Mesa's EGL and OpenGL drivers (Debian/Ubuntu: "
                "sudo apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) or a GPU driver")


def create_context(window: bool = False, device_index: int | None = None) -> moderngl.Context:
    """Create an OpenGL 4.3+ core context.

    Parameters
    ----------
    window : bool
        Attach to the context current in this thread (the viewer's GLFW window) instead of
        creating a headless EGL one.
    device_index : int, optional
        The EGL device of a headless context (a GPU that Ray assigned); default: EGL's default.

    Raises
    ------
    GLUnavailableError
        When no OpenGL 4.3 context can be had, naming what to install (or the device).
    """
    if device_index is not None:
        try:
            return moderngl.create_standalone_context(backend="egl", require=REQUIRED_GL,
                                                      device_index=int(device_index))
        except Exception as exc:  # moderngl/glcontext raise bare Exceptions for a missing device
            raise GLUnavailableError(f"no OpenGL context on EGL device {device_index} "
                                     f"({_reason(exc)})") from None
    try:
        if window:
            ctx = moderngl.create_context(require=REQUIRED_GL)
        else:
            ctx = moderngl.create_standalone_context(backend="egl", require=REQUIRED_GL)
    except Exception as exc:  # moderngl/glcontext raise bare Exceptions for a missing driver
        raise GLUnavailableError(f"no OpenGL {gl_version(REQUIRED_GL)} context ({_reason(exc)}); "
                                 f"{INSTALL_HINT}") from None
    return ctx


def gl_version(code: int) -> str:
    """``430`` -> ``"4.3"``."""
    return f"{code // 100}.{code // 10 % 10}"


def _reason(exc: BaseException) -> str:
    """The first line of a context error; moderngl's version check said in words."""
    text = " ".join(str(exc).strip().splitlines()[:1]) or type(exc).__name__
    found = re.search(r"got version (\d+)", text)
    if found:
        return f"the driver offers only OpenGL {gl_version(int(found.group(1)))}"
    return text[:300]


@contextmanager
def gl_errors():
    """A GL failure mid-render (a lost context, a driver error) as one clear line."""
    try:
        yield
    except moderngl.Error as exc:
        raise GLUnavailableError(f"OpenGL failed while rendering ({exc}); the GPU driver or Mesa "
                                 "may have reset: check the driver, or run on Mesa's llvmpipe "
                                 "(libegl1 libegl-mesa0 libgl1-mesa-dri)") from None


def renderer_name(ctx: moderngl.Context) -> str:
    """The GL renderer string, e.g. 'llvmpipe (LLVM 15.0.6, 256 bits)'."""
    return ctx.info.get("GL_RENDERER", "unknown")
