"""The 2D joints placed on a picture (Hornung et al. 2007, §4): type, files, readers, drawing.

* :class:`Joints2D` holds them; :func:`read_joints` reads charanim's ``charanim.joints/1``
  files, AnimatedDrawings ``char_cfg.yaml`` files and COCO keypoint files; :func:`write_joints`
  writes the first, atomically.
* :func:`draw_joints` draws them over the picture.
"""

from __future__ import annotations

from charanim.joints.animated_drawings import AD_TO_CANONICAL, joints_from_char_cfg
from charanim.joints.coco import COCO_KEYPOINTS, joints_from_coco, joints_from_coco_keypoints
from charanim.joints.draw import draw_joints
from charanim.joints.model import FORMAT, MARGIN, Joints2D, write_joints
from charanim.joints.read import read_joints

__all__ = [
    "AD_TO_CANONICAL",
    "COCO_KEYPOINTS",
    "FORMAT",
    "MARGIN",
    "Joints2D",
    "draw_joints",
    "joints_from_char_cfg",
    "joints_from_coco",
    "joints_from_coco_keypoints",
    "read_joints",
    "write_joints",
]
