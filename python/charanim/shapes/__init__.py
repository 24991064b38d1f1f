"""Shape templates and their fit to a picture (paper §6).

* :mod:`~charanim.shapes.templates`: the front, half-profile and side templates, layered
  meshes built around a 2D skeleton (Fig. 3);
* :mod:`~charanim.shapes.select`: the template for a view, from the fitted camera;
* :mod:`~charanim.shapes.silhouette`: the character's silhouette (mask, alpha or GrabCut);
* :mod:`~charanim.shapes.snap`: snapping an outline to the silhouette (active contours);
* :mod:`~charanim.shapes.fit`: T -> D -> T' -> T_o and :class:`FittedShape`, from
  :mod:`~charanim.shapes.measure` (part widths and toes on the silhouette),
  :mod:`~charanim.shapes.arap` (the ARAP steps on the handles), :mod:`~charanim.shapes.folds`
  (folded triangles), :mod:`~charanim.shapes.align` (T': the outline snapped) and
  :mod:`~charanim.shapes.weights` (bone weights and inflation);
* :mod:`~charanim.shapes.draw`: debug pictures.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from charanim.shapes.draw import draw_mesh, draw_silhouette
    from charanim.shapes.fit import (
        FittedShape,
        fit_shape,
        fit_template,
        flipped_triangles,
        held_bone_vertices,
        snap_shape,
        start_shape,
    )
    from charanim.shapes.select import TemplateChoice, select_template, view_angle
    from charanim.shapes.templates import LAYERS, PART_RADIUS, TEMPLATES, Template, build_template

# The names are imported when first used (PEP 562): the fit pulls in scipy.ndimage, which
# animating a prepared character, which needs only the templates, never uses.
_MODULE_OF: dict[str, str] = {
    **dict.fromkeys(("draw_mesh", "draw_silhouette"), "draw"),
    **dict.fromkeys(
        (
            "FittedShape",
            "fit_shape",
            "fit_template",
            "flipped_triangles",
            "held_bone_vertices",
            "snap_shape",
            "start_shape",
        ),
        "fit",
    ),
    **dict.fromkeys(("TemplateChoice", "select_template", "view_angle"), "select"),
    **dict.fromkeys(
        ("LAYERS", "PART_RADIUS", "TEMPLATES", "Template", "build_template"), "templates"
    ),
}


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


__all__ = [
    "LAYERS",
    "PART_RADIUS",
    "TEMPLATES",
    "FittedShape",
    "Template",
    "TemplateChoice",
    "build_template",
    "draw_mesh",
    "draw_silhouette",
    "fit_shape",
    "fit_template",
    "flipped_triangles",
    "held_bone_vertices",
    "select_template",
    "snap_shape",
    "start_shape",
    "view_angle",
]
