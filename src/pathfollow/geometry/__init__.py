"""Paths and their moving frames."""

from pathfollow.geometry.bspline import BSplinePath, PathData, path_derivatives, path_position
from pathfollow.geometry.frames import (
    FRAME_KINDS,
    FramedPath,
    FrameValue,
    make_framed_path,
    sample_frames,
)

__all__ = [
    "FRAME_KINDS",
    "BSplinePath",
    "FrameValue",
    "FramedPath",
    "PathData",
    "make_framed_path",
    "path_derivatives",
    "path_position",
    "sample_frames",
]
