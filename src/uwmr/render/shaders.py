"""Shader loading: ``.glsl`` files from the package, composed with ``#include`` and ``USE_X`` defines."""

from __future__ import annotations

import re
from importlib import resources

import moderngl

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
            defines: dict | None = None, **kwargs) -> moderngl.Program:
    """Compile and link a program from shader files; on error raise with the numbered source."""
    sources = {"vertex_shader": compose(vertex, defines)}
    if fragment:
        sources["fragment_shader"] = compose(fragment, defines)
    try:
        return ctx.program(**sources, **kwargs)
    except moderngl.Error as exc:
        listing = "\n\n".join(f"--- {k} ---\n{_numbered(v)}" for k, v in sources.items())
        raise RuntimeError(f"shader compile error in {vertex}/{fragment}:\n{exc}\n{listing}") from None


def compute(ctx: moderngl.Context, name: str, defines: dict | None = None) -> moderngl.ComputeShader:
    src = compose(name, defines)
    try:
        return ctx.compute_shader(src)
    except moderngl.Error as exc:
        raise RuntimeError(f"shader compile error in {name}:\n{exc}\n{_numbered(src)}") from None
