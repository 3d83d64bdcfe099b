"""Finding the OpenXR runtime and opening an instance and a system on it.

The runtime is the system's active one (SteamVR, Monado, Meta's, chosen by the OpenXR loader), or
with ``--runtime simulated`` the Monado that ``make xr-runtime`` builds into the project's cache
folder: its simulated HMD and null compositor run a real session with no headset and no GPU.
Every failure here is one :class:`XrUnavailableError` line naming what to install or do.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from ..errors import UwmrError, first_line

#: The Monado release ``make xr-runtime`` builds.
MONADO_VERSION = "25.0.0"
#: Seconds to wait for a headset to appear (XR_ERROR_FORM_FACTOR_UNAVAILABLE) before giving up:
#: a runtime may still be starting its drivers when the session opens.
FORM_FACTOR_WAIT = 3.0
INSTALL_HINT = ("install and start an OpenXR runtime (SteamVR, Monado or the headset maker's) and "
                "make it the active one, or build the simulated one with `make xr-runtime` and pass "
                "--runtime simulated")


class XrUnavailableError(UwmrError):
    """No usable OpenXR runtime, binding or headset."""


class SessionLostError(UwmrError):
    """The runtime lost the session (headset unplugged, runtime crashed): the CLI exits 1."""


def project_root() -> Path:
    """The source tree holding the package (``src/uwmr`` -> the repository root)."""
    return Path(__file__).resolve().parents[3]


def runtime_caches() -> list:
    """Where ``make xr-runtime`` builds (scripts/xr_runtime.sh): ``UWMR_XR_RUNTIME_CACHE`` alone
    when set; else the user's cache, shared by every clone, then the clone's own ``.cache``."""
    if "UWMR_XR_RUNTIME_CACHE" in os.environ:
        return [Path(os.environ["UWMR_XR_RUNTIME_CACHE"])]
    home = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return [Path(home) / "uwmr" / "xr-runtime", project_root() / ".cache" / "xr-runtime"]


def simulated_manifest() -> Path:
    """The manifest of the Monado that ``make xr-runtime`` built (:func:`runtime_caches`); raises
    :class:`XrUnavailableError` when it is not built."""
    found = [c / f"build-{MONADO_VERSION}" / "openxr_monado-dev.json" for c in runtime_caches()]
    manifest = next((m for m in found if m.is_file()), found[0])
    if not manifest.is_file():
        raise XrUnavailableError(f"--runtime simulated: the simulated runtime is not built ({manifest} "
                                 "is missing); run `make xr-runtime` in the uwmr source tree")
    return manifest


def simulated_environment(manifest) -> dict:
    """The environment that selects Monado's simulated HMD and null compositor (the issue's
    ``XR_RUNTIME_JSON``, ``XRT_COMPOSITOR_NULL=1``, ``SIMULATED_ENABLE=1``)."""
    return {"XR_RUNTIME_JSON": str(manifest), "XRT_COMPOSITOR_NULL": "1", "SIMULATED_ENABLE": "1"}


def use_runtime(runtime: str) -> None:
    """Point this process's OpenXR loader at ``runtime``: ``"system"`` (the active runtime) or
    ``"simulated"``. The loader reads the environment when the instance is created."""
    if runtime == "simulated":
        os.environ.update(simulated_environment(simulated_manifest()))
        # Monado logs its prober and others at info level; keep its warnings and errors only.
        for key in ("XRT_LOG", "PROBER_LOG", "XRT_COMPOSITOR_LOG"):
            os.environ.setdefault(key, "warn")
        # Two simulated controllers (Monado's "simple" ones, khr/simple_controller), tracked in
        # front of the head, so the actions have something to bind to.
        os.environ.setdefault("SIMULATED_LEFT", "simple")
        os.environ.setdefault("SIMULATED_RIGHT", "simple")
    elif runtime != "system":
        raise XrUnavailableError(f"--runtime {runtime!r}: expected system or simulated")


def available_extensions() -> list:
    """The instance extensions the runtime offers; one line when there is no runtime at all."""
    import xr
    try:
        names = [e.extension_name for e in xr.enumerate_instance_extension_properties()]
        return [n.decode() if isinstance(n, bytes) else str(n) for n in names]
    except xr.RuntimeUnavailableError:
        raise XrUnavailableError(f"no OpenXR runtime: {INSTALL_HINT}") from None
    except xr.XrException as exc:
        raise XrUnavailableError(f"the OpenXR runtime failed to start ({first_line(exc)}); "
                                 f"{INSTALL_HINT}") from None


def create_instance(extensions: list, name: str = "uwmr"):
    """An instance with ``extensions`` enabled, and the runtime's name and version as text."""
    import xr
    try:
        instance = xr.create_instance(xr.InstanceCreateInfo(
            application_info=xr.ApplicationInfo(application_name=name, engine_name="uwmr",
                                                api_version=xr.Version(1, 0, 0)),
            enabled_extension_names=list(extensions)))
    except xr.RuntimeUnavailableError:
        raise XrUnavailableError(f"no OpenXR runtime: {INSTALL_HINT}") from None
    except xr.XrException as exc:
        raise XrUnavailableError(f"the OpenXR runtime refused an instance ({first_line(exc)})") from None
    props = xr.get_instance_properties(instance)
    runtime = props.runtime_name
    runtime = runtime.decode() if isinstance(runtime, bytes) else str(runtime)
    return instance, f"{runtime} {xr.Version(props.runtime_version)}"


def get_system(instance, runtime_name: str, wait: float = FORM_FACTOR_WAIT, clock=time.monotonic,
               sleep=time.sleep):
    """The head-mounted display's system id, retried for ``wait`` seconds while the runtime says
    none is connected (XR_ERROR_FORM_FACTOR_UNAVAILABLE), then one line."""
    import xr
    deadline = clock() + wait
    while True:
        try:
            return xr.get_system(instance, xr.SystemGetInfo(form_factor=xr.FormFactor.HEAD_MOUNTED_DISPLAY))
        except xr.FormFactorUnavailableError:
            if clock() >= deadline:
                raise XrUnavailableError(
                    f"no headset connected: {runtime_name} answered XR_ERROR_FORM_FACTOR_UNAVAILABLE "
                    f"for {wait:g} s; connect and switch on the headset, or pass --runtime simulated") from None
            sleep(0.25)
        except xr.XrException as exc:
            raise XrUnavailableError(f"{runtime_name} has no head-mounted display ({first_line(exc)})") from None
