"""The colour swapchain the eyes are drawn into: both eyes side by side in one image (2W x H),
each view's ``subImage.imageRect`` its half, so one acquire/release serves the frame.

The format is chosen from what the runtime offers. With an sRGB format the runtime reads the
image as sRGB-encoded and GL encodes as it stores (GL_FRAMEBUFFER_SRGB); with a linear (UNORM or
float) one the runtime encodes for the display itself, so the renderer writes linear light. In both
cases the output pass stores linear values with GL_FRAMEBUFFER_SRGB on: the image is encoded once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GL_RGBA8, GL_SRGB8_ALPHA8, GL_RGB10_A2, GL_RGBA16F = 0x8058, 0x8C43, 0x8059, 0x881A
#: In order of preference: sRGB 8 bit (what the compositors sample fastest, encoded by GL), then
#: linear 8 bit, 10 bit and half float.
PREFERRED = (GL_SRGB8_ALPHA8, GL_RGBA8, GL_RGB10_A2, GL_RGBA16F)
SRGB_FORMATS = {GL_SRGB8_ALPHA8}


def choose_format(offered) -> tuple:
    """``(format, srgb)``: the first of :data:`PREFERRED` the runtime offers (its first one when it
    offers none of them), and whether it is sRGB-encoded."""
    offered = [int(f) for f in offered]
    if not offered:
        from .runtime import XrUnavailableError
        raise XrUnavailableError("the OpenXR runtime offers no swapchain formats for OpenGL")
    fmt = next((f for f in PREFERRED if f in offered), offered[0])
    return fmt, fmt in SRGB_FORMATS


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> sRGB-encoded [0, 1] (IEC 61966-2-1)."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


@dataclass
class EyeRect:
    """One view's part of the swapchain image, in pixels (GL rows: y from the bottom)."""

    x: int
    y: int
    width: int
    height: int


class StereoSwapchain:
    """One ``width*2`` x ``height`` colour swapchain for both views, with a moderngl framebuffer
    over each of its images."""

    def __init__(self, session, ctx, width: int, height: int, offered_formats, views: int = 2):
        import xr
        self.format, self.srgb = choose_format(offered_formats)
        self.width, self.height, self.views = width * views, height, views
        self.handle = xr.create_swapchain(session, xr.SwapchainCreateInfo(
            usage_flags=xr.SwapchainUsageFlags.COLOR_ATTACHMENT_BIT | xr.SwapchainUsageFlags.SAMPLED_BIT,
            format=self.format, sample_count=1, width=self.width, height=height, face_count=1,
            array_size=1, mip_count=1))
        images = xr.enumerate_swapchain_images(self.handle, xr.SwapchainImageOpenGLKHR)
        dtype = "f2" if self.format == GL_RGBA16F else "f1"
        self.textures = [ctx.external_texture(int(i.image), (self.width, height), 4, 0, dtype)
                         for i in images]
        self.framebuffers = [ctx.framebuffer([t]) for t in self.textures]
        self.rects = [EyeRect(v * width, 0, width, height) for v in range(views)]
        self.index = None

    def acquire(self):
        """Acquire and wait for the next image; its framebuffer."""
        import xr
        self.index = xr.acquire_swapchain_image(self.handle, xr.SwapchainImageAcquireInfo())
        xr.wait_swapchain_image(self.handle, xr.SwapchainImageWaitInfo(timeout=xr.INFINITE_DURATION))
        return self.framebuffers[self.index]

    def read(self, view: int) -> np.ndarray:
        """View ``view``'s half of the acquired image as the eye sees it: (h, w, 3) uint8, top row
        first, sRGB-encoded (a linear format is encoded here, as the runtime would)."""
        r = self.rects[view]
        fbo = self.framebuffers[self.index]
        if self.format == GL_RGBA16F:
            data = np.frombuffer(fbo.read(viewport=(r.x, r.y, r.width, r.height), components=4,
                                          dtype="f4"), np.float32)
            rgb = data.reshape(r.height, r.width, 4)[::-1, :, :3]
            return np.round(srgb_encode(rgb) * 255).astype(np.uint8)
        data = np.frombuffer(fbo.read(viewport=(r.x, r.y, r.width, r.height), components=4), np.uint8)
        rgb = data.reshape(r.height, r.width, 4)[::-1, :, :3].copy()
        if not self.srgb:
            rgb = np.round(srgb_encode(rgb / 255.0) * 255).astype(np.uint8)
        return rgb

    def release_image(self) -> None:
        import xr
        xr.release_swapchain_image(self.handle, xr.SwapchainImageReleaseInfo())
        self.index = None

    def destroy(self) -> None:
        import xr
        for f in self.framebuffers:
            f.release()
        xr.destroy_swapchain(self.handle)
