"""The OpenGL context a session renders with and its OpenXR graphics binding.

- ``egl``: a headless EGL context (no X server), bound through ``XR_MNDX_egl_enable`` (Monado).
- ``glx``: a hidden GLFW window's GLX context, ``XrGraphicsBindingOpenGLXlibKHR`` of
  ``XR_KHR_opengl_enable``: what desktop runtimes (SteamVR, Monado) take on Linux.
- ``wgl``: the same window's WGL context on Windows, ``XrGraphicsBindingOpenGLWin32KHR``
  (written to the specification, untested: no Windows runtime here).

Each gives a moderngl context attached to the GL context the runtime is told about, so the
renderer draws straight into the runtime's swapchain textures.
"""

from __future__ import annotations

import ctypes
import os
import sys
from dataclasses import dataclass, field

from .runtime import XrUnavailableError

KHR_OPENGL = "XR_KHR_opengl_enable"
MNDX_EGL = "XR_MNDX_egl_enable"
BINDINGS = ("auto", "egl", "glx", "wgl")


def choose_binding(requested: str, extensions, runtime: str = "the OpenXR runtime",
                   platform: str = sys.platform, display=None) -> str:
    """The binding to use: ``requested``, or for ``auto`` WGL on Windows, GLX with an X display,
    else EGL; one line when the runtime cannot take it.

    Parameters
    ----------
    requested : str
        One of :data:`BINDINGS`.
    extensions : iterable of str
        The runtime's instance extensions.
    display : str or None
        The X display (``$DISPLAY``); ``None`` reads the environment.
    """
    if requested not in BINDINGS:
        raise XrUnavailableError(f"--binding {requested!r}: expected one of {', '.join(BINDINGS)}")
    extensions = set(extensions)
    if KHR_OPENGL not in extensions:
        raise XrUnavailableError(f"{runtime} offers no OpenGL binding ({KHR_OPENGL} is not among its "
                                 "extensions); uwmr draws with OpenGL: use a runtime that has it "
                                 "(SteamVR, Monado, the Meta PC runtime)")
    display = os.environ.get("DISPLAY") if display is None else display
    if requested == "auto":
        if platform.startswith("win"):
            return "wgl"
        if display:
            return "glx"
        if MNDX_EGL in extensions:
            return "egl"
        raise XrUnavailableError(f"no X display ($DISPLAY is unset) and {runtime} has no {MNDX_EGL} "
                                 "for a headless EGL binding; run under an X server (xvfb-run)")
    if requested == "egl" and MNDX_EGL not in extensions:
        raise XrUnavailableError(f"--binding egl: {runtime} has no {MNDX_EGL}; use --binding glx")
    if requested == "glx" and not display:
        raise XrUnavailableError("--binding glx: no X display ($DISPLAY is unset); run under an X "
                                 "server (xvfb-run) or use --binding egl")
    return requested


def extensions_for(binding: str) -> list:
    """The instance extensions ``binding`` needs."""
    return [KHR_OPENGL, MNDX_EGL] if binding == "egl" else [KHR_OPENGL]


@dataclass
class GLBinding:
    """A current GL context (``ctx``, moderngl) and the binding structure chained to
    ``XrSessionCreateInfo.next`` (``pointer``)."""

    name: str
    ctx: object
    pointer: ctypes.c_void_p
    _keep: list = field(default_factory=list)   # the structure and handles it points at
    _release: object = None

    def release(self) -> None:
        if self._release is not None:
            self._release()
            self._release = None


def _moderngl():
    """moderngl over the GL context current in this thread (EGL, GLX or WGL alike: moderngl's
    default loader resolves GL through the current context). ``init_context`` each time, as
    ``create_context`` would hand back a previous session's context."""
    import moderngl

    from ..gl.context import REQUIRED_GL, gl_version
    try:
        moderngl.init_context()
        ctx = moderngl.get_context()
    except Exception as exc:  # moderngl raises bare Exceptions for a missing driver
        from ..errors import first_line
        raise XrUnavailableError(f"no OpenGL context for the headset ({first_line(exc)})") from None
    if ctx.version_code < REQUIRED_GL:
        raise XrUnavailableError(f"the headset's OpenGL context has {gl_version(ctx.version_code)}; uwmr "
                                 f"needs {gl_version(REQUIRED_GL)}")
    return ctx


def egl_binding() -> GLBinding:
    """A headless EGL 4.5 core context (pbuffer), bound through ``XR_MNDX_egl_enable``."""
    import xr
    if not os.environ.get("DISPLAY"):
        os.environ.setdefault("EGL_PLATFORM", "surfaceless")  # Mesa: no X server to open
    from OpenGL import EGL
    display = EGL.eglGetDisplay(EGL.EGL_DEFAULT_DISPLAY)
    if display == EGL.EGL_NO_DISPLAY or not EGL.eglInitialize(display, None, None):
        raise XrUnavailableError("no EGL display for the headset's OpenGL context; install Mesa's EGL "
                                 "(Debian/Ubuntu: sudo apt-get install libegl1 libegl-mesa0)")
    attrs = [EGL.EGL_RED_SIZE, 8, EGL.EGL_GREEN_SIZE, 8, EGL.EGL_BLUE_SIZE, 8, EGL.EGL_ALPHA_SIZE, 8,
             EGL.EGL_RENDERABLE_TYPE, EGL.EGL_OPENGL_BIT, EGL.EGL_SURFACE_TYPE, EGL.EGL_PBUFFER_BIT,
             EGL.EGL_NONE]
    configs, count = (EGL.EGLConfig * 1)(), EGL.EGLint()
    if not EGL.eglChooseConfig(display, attrs, configs, 1, count) or count.value < 1:
        raise XrUnavailableError("no EGL configuration with RGBA8 and OpenGL for the headset")
    config = configs[0]
    surface = EGL.eglCreatePbufferSurface(display, config, [EGL.EGL_WIDTH, 1, EGL.EGL_HEIGHT, 1,
                                                            EGL.EGL_NONE])
    EGL.eglBindAPI(EGL.EGL_OPENGL_API)
    # The context current before the session (a caller's own renderer in this thread) is made
    # current again when the session's is released.
    before = (EGL.eglGetCurrentDisplay(), EGL.eglGetCurrentSurface(EGL.EGL_DRAW),
              EGL.eglGetCurrentSurface(EGL.EGL_READ), EGL.eglGetCurrentContext())
    # A core profile, as the rest of uwmr renders with (moderngl requires 4.3).
    core = [0x3098, 4, 0x30FB, 5, 0x30FD, 0x1, EGL.EGL_NONE]  # MAJOR, MINOR, PROFILE_MASK = CORE
    context = EGL.eglCreateContext(display, config, EGL.EGL_NO_CONTEXT, core)
    if context == EGL.EGL_NO_CONTEXT:
        context = EGL.eglCreateContext(display, config, EGL.EGL_NO_CONTEXT, None)
    if context == EGL.EGL_NO_CONTEXT or not EGL.eglMakeCurrent(display, surface, surface, context):
        raise XrUnavailableError("could not create the headset's EGL OpenGL context")
    ctx = _moderngl()
    binding = xr.GraphicsBindingEGLMNDX(
        get_proc_address=ctypes.cast(EGL.eglGetProcAddress.load(), xr.PFN_xrEglGetProcAddressMNDX),
        display=display, config=config, context=context)

    def release():
        EGL.eglMakeCurrent(display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE, EGL.EGL_NO_CONTEXT)
        EGL.eglDestroySurface(display, surface)
        EGL.eglDestroyContext(display, context)
        if before[3] != EGL.EGL_NO_CONTEXT and before[0] != EGL.EGL_NO_DISPLAY:
            EGL.eglMakeCurrent(*before)

    return GLBinding("egl", ctx, ctypes.cast(ctypes.pointer(binding), ctypes.c_void_p),
                     [binding, display, config, context, surface], release)


def _glfw_window():
    """A hidden 4.3 core GLFW window made current (the GLX or WGL context)."""
    import glfw
    if not glfw.init():
        raise XrUnavailableError("could not open the X display for the headset's OpenGL context "
                                 "(GLFW failed to initialise)")
    glfw.window_hint(glfw.VISIBLE, glfw.FALSE)
    glfw.window_hint(glfw.DOUBLEBUFFER, glfw.FALSE)
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 4)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, glfw.TRUE)
    window = glfw.create_window(64, 64, "uwmr xr", None, None)
    if not window:
        glfw.terminate()
        raise XrUnavailableError("could not create an OpenGL 4.3 window for the headset's context")
    glfw.make_context_current(window)

    def release():
        glfw.make_context_current(None)
        glfw.destroy_window(window)
        glfw.terminate()

    return window, release


def glx_binding() -> GLBinding:
    """A hidden GLFW window's GLX context, ``XrGraphicsBindingOpenGLXlibKHR``."""
    import xr
    from OpenGL import GLX
    window, release = _glfw_window()
    ctx = _moderngl()
    binding = xr.GraphicsBindingOpenGLXlibKHR(x_display=GLX.glXGetCurrentDisplay(),
                                              glx_drawable=GLX.glXGetCurrentDrawable(),
                                              glx_context=GLX.glXGetCurrentContext())
    return GLBinding("glx", ctx, ctypes.cast(ctypes.pointer(binding), ctypes.c_void_p),
                     [binding, window], release)


def wgl_binding() -> GLBinding:  # pragma: no cover - Windows only, untested here
    """A hidden GLFW window's WGL context, ``XrGraphicsBindingOpenGLWin32KHR``."""
    import xr
    from OpenGL import WGL
    window, release = _glfw_window()
    ctx = _moderngl()
    binding = xr.GraphicsBindingOpenGLWin32KHR(h_dc=WGL.wglGetCurrentDC(),
                                               h_glrc=WGL.wglGetCurrentContext())
    return GLBinding("wgl", ctx, ctypes.cast(ctypes.pointer(binding), ctypes.c_void_p),
                     [binding, window], release)


def make_binding(name: str) -> GLBinding:
    return {"egl": egl_binding, "glx": glx_binding, "wgl": wgl_binding}[name]()


def check_gl_requirements(instance, system, ctx, runtime: str) -> None:
    """``xrGetOpenGLGraphicsRequirementsKHR`` (required before the session) against the context's
    GL version; one line when the runtime needs a newer one."""
    import xr
    pfn = ctypes.cast(xr.get_instance_proc_addr(instance, "xrGetOpenGLGraphicsRequirementsKHR"),
                      xr.PFN_xrGetOpenGLGraphicsRequirementsKHR)
    req = xr.GraphicsRequirementsOpenGLKHR()
    xr.check_result(xr.Result(pfn(instance, system, ctypes.byref(req))))
    have = ctx.version_code  # e.g. 450
    need = xr.Version(req.min_api_version_supported)
    if (have // 100, have // 10 % 10) < (need.major, need.minor):
        raise XrUnavailableError(f"{runtime} needs OpenGL {need.major}.{need.minor}; the context has "
                                 f"{have // 100}.{have // 10 % 10}")
