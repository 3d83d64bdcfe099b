"""uwmr: blend virtual 3D objects into underwater 360° video, lit by the video itself.

Follows Thompson, Chalmers and Rhee, "Real-time mixed reality rendering for underwater 360°
videos" (MR360 lighting and composition, §3.1, plus the underwater effects of §3.2).
"""

__version__ = "0.1.0"

from .errors import UwmrError  # noqa: E402,F401
