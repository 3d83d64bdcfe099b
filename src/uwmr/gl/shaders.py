"""Shader loading: ``.glsl`` files from the package, composed with ``#include`` and ``USE_X`` defines."""

from __future__ import annotations

import re
from importlib import resources

import moderngl

from .utils import declare_uniforms

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')
_VERSION = "#version 430 core\n"


def _read(name: str) -> str:
    try:
        return resources.files("uwmr").joinpath("shaders", name).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileNotFoundError(f"shader {name!r} is not in uwmr/shaders") from None


def compose(name: str, defines: dict | None = None) -> str:
    """The source of shader ``name`` with its ``#include "lib/x.glsl"`` lines expanded.

    Each file is included once (later includes of the same file are skipped); an include cycle
    is an error naming the chain.
    """
    head = _VERSION + "".join(f"#define {k} {v}\n" for k, v in (defines or {}).items())
    return head + _expand(name, (), set())


def _expand(name: str, stack: tuple, seen: set) -> str:
    out = []
    for line in _read(name).splitlines():
        m = _INCLUDE.match(line)
        if m:
            inc = m.group(1)
            if inc in stack + (name,):
                raise ValueError("shader #include cycle: " + " -> ".join(stack + (name, inc)))
            if inc not in seen:
                seen.add(inc)
                out.append(_expand(inc, stack + (name,), seen))
        else:
            out.append(line + "\n")
    return "".join(out)


def _numbered(src: str) -> str:
    return "\n".join(f"{i + 1:4d}  {line}" for i, line in enumerate(src.splitlines()))


def program(ctx: moderngl.Context, vertex: str, fragment: str | None = None,
            defines: dict | None = None, tess: tuple | None = None, **kwargs) -> moderngl.Program:
    """Compile and link a program from shader files (``tess``: the tessellation control and
    evaluation shaders' files); on error raise with the numbered source."""
    sources = {"vertex_shader": compose(vertex, defines)}
    if fragment:
        sources["fragment_shader"] = compose(fragment, defines)
    if tess:
        sources["tess_control_shader"] = compose(tess[0], defines)
        sources["tess_evaluation_shader"] = compose(tess[1], defines)
    try:
        prog = ctx.program(**sources, **kwargs)
    except moderngl.Error as exc:
        listing = "\n\n".join(f"--- {k} ---\n{_numbered(v)}" for k, v in sources.items())
        raise RuntimeError(f"shader compile error in {vertex}/{fragment}:\n{exc}\n{listing}") from None
    declare_uniforms(prog, sources.values())
    return prog


def compute(ctx: moderngl.Context, name: str, defines: dict | None = None) -> moderngl.ComputeShader:
    src = compose(name, defines)
    try:
        prog = ctx.compute_shader(src)
    except moderngl.Error as exc:
        raise RuntimeError(f"shader compile error in {name}:\n{exc}\n{_numbered(src)}") from None
    declare_uniforms(prog, [src])
    return prog


class Variants:
    """Programs of one shader pair compiled per set of ``#define`` flags, on first use.

    llvmpipe runs both sides of a branch on a uniform when the branch samples textures (it cannot
    prove the derivatives are not needed), so a switched-off effect still cost its full price: the
    god-ray upsampling added 20 ms to a 720p output pass with god rays off. Flags that switch whole
    features are compile-time ``#define``s instead, and each combination is its own program.
    """

    def __init__(self, ctx: moderngl.Context, vertex: str, fragment: str, defines: dict | None = None,
                 tess: tuple | None = None):
        self.ctx, self.vertex, self.fragment, self.tess = ctx, vertex, fragment, tess
        self.base = dict(defines or {})
        self._programs: dict = {}
        self._vaos: dict = {}

    def get(self, **flags) -> moderngl.Program:
        """The program with ``NAME 1`` for each true flag and ``NAME 0`` for each false one."""
        key = tuple(sorted((k, int(bool(v))) for k, v in flags.items()))
        if key not in self._programs:
            self._programs[key] = program(self.ctx, self.vertex, self.fragment, {**self.base, **dict(key)},
                                          self.tess)
        return self._programs[key]

    def fullscreen(self, prog: moderngl.Program):
        """A vertex array with no attributes for ``prog`` (the full-screen triangle)."""
        if prog.glo not in self._vaos:
            self._vaos[prog.glo] = self.ctx.vertex_array(prog, [])
        return self._vaos[prog.glo]

    def release(self) -> None:
        for v in self._vaos.values():
            v.release()
        for p in self._programs.values():
            p.release()
        self._vaos.clear()
        self._programs.clear()
