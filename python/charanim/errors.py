"""The one exception family of charanim.

Every error that charanim raises on bad input is a :class:`CharanimError`; the
subclasses say which input was wrong. Rust kernels raise the same classes (the
binding crate imports them from here). Numerical outcomes that are not errors, such
as a camera fit that did not converge, are *reported* in result objects instead.
"""

from __future__ import annotations


class CharanimError(Exception):
    """Base class of every charanim error."""


class InputError(CharanimError, ValueError):
    """An argument or file is malformed, out of range or inconsistent."""


class BVHError(InputError):
    """A BVH motion file cannot be read; the message names the file and line."""


class SkeletonMappingError(InputError):
    """A BVH skeleton cannot be mapped onto charanim's canonical skeleton."""


class JointsError(InputError):
    """A 2D joints file or joint dictionary is malformed."""


class ImageError(InputError):
    """A picture or mask cannot be read or is unusable (corrupt, empty, too large)."""


class GeometryError(InputError):
    """Geometry an algorithm cannot work with (self-intersecting outline, zero-area triangle)."""


class ModelFileError(CharanimError):
    """A model file charanim ships is missing or corrupt; the message names it and its sha256."""


class NumericalError(CharanimError, ArithmeticError):
    """A numerical step failed in a way that leaves no usable result."""


__all__ = [
    "BVHError",
    "CharanimError",
    "GeometryError",
    "ImageError",
    "InputError",
    "JointsError",
    "ModelFileError",
    "NumericalError",
    "SkeletonMappingError",
]
