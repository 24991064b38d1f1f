"""Finding the person in a picture by itself: joints and silhouette (issue 15).

:func:`detect` takes a picture and returns a :class:`Detection`: charanim's joints (a
:class:`~charanim.joints.Joints2D` with a confidence per joint), the person's soft mask, a
score and a box. It chooses between the photo path (MediaPipe's BlazePose, shipped in
``models/``, run by LiteRT: :mod:`charanim.detect.blazepose`, :mod:`charanim.detect.photo`)
and the drawing path (:mod:`charanim.detect.drawing`).

The package itself is callable, ``charanim.detect(picture)`` being
``charanim.detect.detect(picture)``, so that the function and its modules share one name
without the one hiding the other.
"""

from __future__ import annotations

import sys
import types
from typing import Any

from charanim.detect.detection import CONFIDENCE_THRESHOLD, SOURCES, Detection, detect


class _CallableModule(types.ModuleType):
    def __call__(self, *args: Any, **kwargs: Any) -> Detection:
        return detect(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule

__all__ = ["CONFIDENCE_THRESHOLD", "SOURCES", "Detection", "detect"]
