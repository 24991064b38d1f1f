"""Several characters, each with its own clip and start time, on one background.

::

    scene = charanim.Scene(background="park.jpg")              # or a colour and a size
    scene.add(hero, "walk_cmu131_01", at=(200, 650), scale=0.6)
    scene.add("ad_char2", "wave_hello_fair", at=(700, 620), start=1.0)
    scene.animate(duration=4).save("park.mp4")

Each character is animated on its own (:func:`charanim.api.animate`, transparent, at its
scale) and its frames are laid over the background so that the point it stands on in its
picture -- the bottom centre of its start mesh ``T_o`` -- lands on ``at``. Before its
``start`` a character holds its first frame, after its clip ends its last. Nearer
characters -- lower feet in the frame -- are drawn on top (:mod:`charanim.scene.compose`).

* :mod:`~charanim.scene.stage`: :class:`Scene` (adding characters, animating);
* :mod:`~charanim.scene.background`: pictures and colours as backgrounds;
* :mod:`~charanim.scene.compose`: placing, depth order and compositing, :class:`SceneAnimation`;
* :mod:`~charanim.scene.file`: the YAML/JSON scene file of ``charanim scene``.
"""

from __future__ import annotations

from charanim.scene.background import parse_colour
from charanim.scene.compose import SceneAnimation
from charanim.scene.stage import ANIMATE_OPTIONS, DEFAULT_FPS, Scene

__all__ = ["ANIMATE_OPTIONS", "DEFAULT_FPS", "Scene", "SceneAnimation", "parse_colour"]
