"""Low-level OpenGL: the context, shader compiling (``#include`` and ``#define`` variants), uniform
and texture helpers, and a live-object counter. ``uwmr.water`` and ``uwmr.render`` build on it."""
