"""The headset's sound: :mod:`uwmr.video.sound` (the window plays through the same player)."""

from ..video.sound import OUTPUTS, SoundPlayer, has_audio, open_output  # noqa: F401

__all__ = ["OUTPUTS", "SoundPlayer", "has_audio", "open_output"]
