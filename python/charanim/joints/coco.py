"""Read the joints of one person from a COCO keypoint annotation file.

A COCO file (``{"images": [...], "annotations": [...], "categories": [...]}``) gives each
person 17 keypoints as a flat list ``[x1, y1, v1, x2, y2, v2, ...]`` in pixels of the image
(origin top-left, y down), in the order of :data:`COCO_KEYPOINTS`. ``v = 0`` means not labelled
(position meaningless), ``v = 1`` labelled but hidden, ``v = 2`` labelled and visible. Labelled
keypoints (``v >= 1``) are used; a hidden one was still placed by the annotator, so it is kept
as an ordinary, active joint. COCO's left and right are the person's own, as charanim's are.

The mapping:

============================  ==============================================================
charanim                      from COCO
============================  ==============================================================
``[lr]_shoulder``, ...        the keypoint of that name (shoulder, elbow, wrist, hip, knee,
                              ankle: COCO's wrist and ankle are the joints, not the tips)
``pelvis``                    midpoint of the two hips (only when both are labelled)
``neck``                      midpoint of the two shoulders (only when both are labelled)
``spine``                     midpoint of ``pelvis`` and ``neck``; :mod:`charanim.skeleton`
                              puts the chest about halfway between them
``head``                      midpoint of the ears when both are labelled (the head's centre,
                              at eye height); else midpoint of the eyes when both are; else
                              the mean of whatever of nose, eyes and ears is labelled (a face
                              seen from the side)
============================  ==============================================================

No crown of the head, hand tip or toe is derived: COCO has nothing to derive them from.

Choosing the person (``read_joints(path, person=..., image=...)``):

* ``image`` picks the image, by ``file_name`` (``"000000000785.jpg"``) or by ``id`` (an int).
  It may be left out when the file's person annotations are all on one image, or when
  ``person`` is an annotation id (which implies the image).
* ``person`` picks the annotation: an int that is an annotation ``id`` of the file, or else
  an index into the chosen image's people ordered by decreasing ``area`` (``0`` is the
  largest). An int that is both an id and a valid index of a *different* annotation is refused
  as ambiguous. Left out, the largest person (by ``area``) of the image is taken.

Only annotations with at least one labelled keypoint count as people.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np

from charanim.errors import JointsError
from charanim.joints.model import Joints2D

#: COCO's 17 keypoint names, in the order of the ``keypoints`` list.
COCO_KEYPOINTS: Final[tuple[str, ...]] = (
    "nose",
    "left_eye",
    "right_eye",
    "left_ear",
    "right_ear",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
)

#: COCO keypoint -> charanim joint, for the keypoints that are joints themselves.
COCO_TO_CANONICAL: Final[dict[str, str]] = {
    f"{side}_{part}": f"{side[0]}_{part}"
    for side in ("left", "right")
    for part in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")
}


def is_coco(data: object) -> bool:
    """Whether a parsed JSON document looks like a COCO annotation file."""
    return isinstance(data, Mapping) and "annotations" in data and "images" in data


def _keypoints(ann: Mapping[str, Any], source: str) -> np.ndarray:
    """(17, 3) float array of an annotation's keypoints."""
    kp = ann.get("keypoints")
    if not isinstance(kp, Sequence) or len(kp) != 3 * len(COCO_KEYPOINTS):
        raise JointsError(
            f"{source}: annotation {ann.get('id')!r} must have {3 * len(COCO_KEYPOINTS)} "
            "keypoint values (x, y, v for each of COCO's 17 keypoints)"
        )
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in kp):
        raise JointsError(f"{source}: annotation {ann.get('id')!r} has non-numeric keypoints")
    return np.asarray(kp, dtype=np.float64).reshape(len(COCO_KEYPOINTS), 3)


def _is_person(ann: object) -> bool:
    if not isinstance(ann, Mapping):
        return False
    kp = ann.get("keypoints")
    return isinstance(kp, Sequence) and any(isinstance(v, int | float) and v > 0 for v in kp[2::3])


def _select(data: Mapping[str, Any], person: int | None, image: str | int | None, source: str):
    images = data["images"]
    anns = data["annotations"]
    if not isinstance(images, list) or not isinstance(anns, list):
        raise JointsError(f"{source}: 'images' and 'annotations' must be lists")
    for what, items, keys in (("image", images, ("id",)), ("annotation", anns, ("id", "image_id"))):
        for i, item in enumerate(items):
            for key in keys:
                value = item.get(key) if isinstance(item, Mapping) else None
                if value is not None and not isinstance(value, int | str):
                    raise JointsError(
                        f"{source}: {what} {i}: '{key}' must be an integer or a string, got "
                        f"{type(value).__name__}"
                    )
    by_id = {im.get("id"): im for im in images if isinstance(im, Mapping)}
    people = [a for a in anns if _is_person(a)]
    if person is not None and (not isinstance(person, int) or isinstance(person, bool)):
        raise JointsError(f"{source}: person= must be an annotation id or an index, got {person!r}")

    if image is not None:
        if isinstance(image, str):
            matches = [im for im in by_id.values() if im.get("file_name") == image]
        elif isinstance(image, int) and not isinstance(image, bool):
            matches = [by_id[image]] if image in by_id else []
        else:
            raise JointsError(f"{source}: image= must be a file name or an image id, got {image!r}")
        if not matches:
            raise JointsError(f"{source}: no image {image!r} in the file")
        chosen_image = matches[0]
    else:
        chosen_image = None

    by_ann_id = {a.get("id"): a for a in people}
    if person is not None and person in by_ann_id:
        ann = by_ann_id[person]
        if chosen_image is not None and ann.get("image_id") != chosen_image.get("id"):
            raise JointsError(
                f"{source}: annotation {person} is on image {ann.get('image_id')!r}, "
                f"not on image {image!r}"
            )
        chosen_image = by_id.get(ann.get("image_id"))
        if chosen_image is None:
            raise JointsError(f"{source}: annotation {person} names an image the file lacks")
        ranked = _ranked([a for a in people if a.get("image_id") == chosen_image.get("id")])
        if 0 <= person < len(ranked) and ranked[person] is not ann:
            raise JointsError(
                f"{source}: person={person} is ambiguous: both an annotation id and the "
                "index of another person on the image"
            )
        return ann, chosen_image

    if chosen_image is None:
        image_ids = sorted({a.get("image_id") for a in people}, key=str)
        if len(image_ids) > 1:
            raise JointsError(
                f"{source}: the file has people on {len(image_ids)} images; choose one "
                "with image= (file name or id) or give an annotation id as person="
            )
        if not image_ids:
            raise JointsError(f"{source}: no person with labelled keypoints in the file")
        chosen_image = by_id.get(image_ids[0])
        if chosen_image is None:
            raise JointsError(
                f"{source}: the annotations name image {image_ids[0]!r}, which the file lacks"
            )
    ranked = _ranked([a for a in people if a.get("image_id") == chosen_image.get("id")])
    if not ranked:
        raise JointsError(f"{source}: no person with labelled keypoints on image {image!r}")
    index = 0 if person is None else person
    if not 0 <= index < len(ranked):
        raise JointsError(
            f"{source}: person={person} is neither an annotation id nor an index of the "
            f"{len(ranked)} people on the image"
        )
    return ranked[index], chosen_image


def _ranked(anns: list[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """People by decreasing area (stable: ties keep file order)."""

    def area(a: Mapping[str, Any]) -> float:
        value = a.get("area", 0.0)
        return float(value) if isinstance(value, int | float) else 0.0

    return sorted(anns, key=lambda a: -area(a))


def _mean(points: np.ndarray) -> tuple[float, float]:
    x, y = points.mean(axis=0)
    return float(x), float(y)


def joints_from_coco_keypoints(
    keypoints: np.ndarray, width: int, height: int, *, source: str = "<coco>"
) -> Joints2D:
    """Convert one person's COCO keypoints to charanim's joints (see the module's table).

    Parameters
    ----------
    keypoints : (17, 3) float array
        ``(x, y, v)`` of each of :data:`COCO_KEYPOINTS`.
    width, height : int
        The image's size in pixels.
    source : str
        What to call the input in error messages.

    Returns
    -------
    Joints2D
    """
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.shape != (len(COCO_KEYPOINTS), 3):
        raise JointsError(f"{source}: COCO keypoints must be a (17, 3) array, got {kp.shape}")
    labelled = {name: kp[i, :2] for i, name in enumerate(COCO_KEYPOINTS) if kp[i, 2] > 0}
    joints: dict[str, tuple[float, float]] = {
        COCO_TO_CANONICAL[n]: (float(xy[0]), float(xy[1]))
        for n, xy in labelled.items()
        if n in COCO_TO_CANONICAL
    }

    def midpoint(a: str, b: str) -> tuple[float, float] | None:
        if a in labelled and b in labelled:
            return _mean(np.stack([labelled[a], labelled[b]]))
        return None

    if (pelvis := midpoint("left_hip", "right_hip")) is not None:
        joints["pelvis"] = pelvis
    if (neck := midpoint("left_shoulder", "right_shoulder")) is not None:
        joints["neck"] = neck
    if pelvis is not None and neck is not None:
        joints["spine"] = _mean(np.array([pelvis, neck]))
    head = midpoint("left_ear", "right_ear") or midpoint("left_eye", "right_eye")
    if head is None:
        face = [labelled[n] for n in COCO_KEYPOINTS[:5] if n in labelled]
        head = _mean(np.stack(face)) if face else None
    if head is not None:
        joints["head"] = head
    return Joints2D._checked(width, height, joints, (), source)


def joints_from_coco(
    data: Mapping[str, Any],
    *,
    person: int | None = None,
    image: str | int | None = None,
    source: str = "<coco>",
) -> Joints2D:
    """Read one person of a parsed COCO keypoint file (how ``person``/``image`` choose: above).

    Parameters
    ----------
    data : mapping
        The parsed file, with ``images`` and ``annotations``.
    person : int, optional
        Annotation id, or index into the image's people by decreasing area.
    image : str or int, optional
        The image's ``file_name`` or ``id``.
    source : str
        What to call the file in error messages.

    Returns
    -------
    Joints2D
        In the chosen image's size (its ``width`` and ``height`` entries).

    Raises
    ------
    JointsError
        If the choice is missing, ambiguous or matches nothing, or the annotation or image
        entry is malformed.
    """
    if not is_coco(data):
        raise JointsError(f"{source}: not a COCO annotation file (needs images, annotations)")
    ann, im = _select(data, person, image, source)
    keypoints = _keypoints(ann, source)
    where = f"{source} (annotation {ann.get('id')!r})"
    return joints_from_coco_keypoints(keypoints, im.get("width"), im.get("height"), source=where)


__all__ = [
    "COCO_KEYPOINTS",
    "COCO_TO_CANONICAL",
    "is_coco",
    "joints_from_coco",
    "joints_from_coco_keypoints",
]
