"""Camera and start-pose determination (paper §5): ``P = K R(α, β, γ) [I | -C]`` fitted to a
picture's 2D joints over every frame of a clip by batched Levenberg-Marquardt.

See :mod:`charanim.camera.model` for the conventions (pixels, Euler angles, ``R0``).
"""

from __future__ import annotations

from charanim.camera.fit import CameraFit, fit_camera
from charanim.camera.model import project

__all__ = ["CameraFit", "fit_camera", "project"]
