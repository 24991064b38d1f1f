"""Mapping a BVH skeleton onto charanim's canonical skeleton (:mod:`charanim.skeleton`).

A canonical joint is found on a BVH skeleton in one of two ways (:class:`JointSource`):
a BVH joint, or a point on the segment between two BVH joints (usually a joint and its
child or End Site), ``(1 - t) * from + t * to``.

The automatic matcher (:func:`map_skeleton`) reads names first, structure second:

* A name is split into words (camelCase, ``_``, ``.``, ``-``, spaces; a namespace such as
  ``mixamorig:`` or a ``Bip01`` prefix is dropped) and a side marker is taken from its
  start or end: ``Left``/``L``/``l``/``left_``, ``Right``/``R``/``r``, also glued on
  (``lhand``). The remaining words name a body part, with synonyms (upper arm: ``Arm``,
  ``UpperArm``, ``Shoulder``, ``Shldr``; forearm: ``ForeArm``, ``LowerArm``, ``Elbow``; thigh:
  ``UpLeg``, ``Thigh``, ``UpperLeg``, ``Hip``; shin: ``Leg``, ``Shin``, ``LowerLeg``,
  ``Knee``; foot: ``Foot``, ``Ankle``; hand: ``Hand``, ``Wrist``).
* Limbs are found from their end: the wrist is the topmost hand/wrist joint of a side;
  the elbow is its nearest forearm-named ancestor (else its parent); the shoulder is the
  elbow's nearest ancestor named arm *or* shoulder (else its parent). That resolves the
  naming traps by structure: in Mixamo naming ``LeftShoulder`` is the clavicle and
  ``LeftArm`` the shoulder joint (the nearer ancestor of ``LeftForeArm``), while in CMU's
  3ds Max release ``LeftShoulder`` is the shoulder itself (its parent is ``LeftCollar``).
  Legs likewise: ankle, then knee, then hip (``LeftHip`` in CMU, ``LeftUpLeg`` in Mixamo;
  CMU's ``LHipJoint`` is a pelvis bone and never matches).
* Centre joints are placed by geometry, measured over all frames (rigid chains make the
  result a fixed blend): ``pelvis`` is the midpoint of the two hip joints; ``neck`` is the
  point of the root-to-head chain level with the two shoulder joints (the base of the
  neck); ``spine`` is halfway along that chain between pelvis and neck; ``head`` is
  midway between the head joint and the end of the head's chain (its End Site, the
  crown), which is ``head_top``.
* Extras: ``*_hand`` is the end of the hand's chain (middle finger where there are
  fingers), ``*_toe`` the end of the foot's chain.

A mapping file overrides the matcher, joint by joint (:func:`read_mapping`)::

    {
      "format": "charanim.mapping/1",
      "joints": {
        "pelvis": "Hips",
        "head": {"from": "Head", "to": "Head/End", "t": 0.5},
        "l_toe": null
      }
    }

Each entry is a BVH joint name, a blend ``{"from", "to", "t"}`` (``t`` in [0, 1]), or
``null`` to leave an extra joint unmapped. End Sites are named ``"<joint>/End"``.
Joints the file does not list are matched automatically.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from charanim.errors import SkeletonMappingError
from charanim.motion.bvh import BVH
from charanim.motion.kinematics import FloatArray
from charanim.motion.names import (
    _CENTRE,
    _LIMB,
    _NOT_CROWN,
    _SIDE_FINGERS,
    JointName,
    parse_joint_name,
)
from charanim.skeleton import ALL_JOINTS, EXTRA_JOINTS, JOINTS

#: The ``format`` value of a mapping document.
MAPPING_FORMAT = "charanim.mapping/1"

#: Larger mapping files than this are refused unread (a mapping is a few dozen lines).
MAX_MAPPING_BYTES = 1 << 20

#: The longest number accepted in a mapping file, in characters.
MAX_NUMBER_CHARS = 100


class _LongNumberError(ValueError):
    """A JSON number longer than MAX_NUMBER_CHARS (raised inside ``json.loads``)."""


def _short_int(text: str) -> int:
    if len(text) > MAX_NUMBER_CHARS:
        raise _LongNumberError(text)
    return int(text)


def _short_float(text: str) -> float:
    if len(text) > MAX_NUMBER_CHARS:
        raise _LongNumberError(text)
    return float(text)


@dataclass(frozen=True)
class JointSource:
    """Where a canonical joint sits on a BVH skeleton.

    Attributes
    ----------
    joint : str
        A BVH joint (or End Site, ``"<joint>/End"``) name.
    to : str or None
        A second BVH joint; the canonical joint is then ``(1 - t) * joint + t * to``.
    t : float
        The blend fraction (0 when ``to`` is None).
    """

    joint: str
    to: str | None = None
    t: float = 0.0

    def __str__(self) -> str:
        if self.to is None:
            return self.joint
        return f"{self.joint} -> {self.to} @ {self.t:.4g}"

    def to_json(self) -> str | dict[str, Any]:
        """The mapping-file form of this entry."""
        if self.to is None:
            return self.joint
        return {"from": self.joint, "to": self.to, "t": self.t}

    def evaluate(self, bvh: BVH, positions: FloatArray) -> FloatArray:
        """The point in every frame.

        Parameters
        ----------
        bvh : BVH
            The skeleton the names refer to.
        positions : (F, J, 3) float array
            World positions of the BVH joints.

        Returns
        -------
        (F, 3) float array
        """
        a = positions[:, bvh.index(self.joint)]
        if self.to is None:
            return a.copy()
        b = positions[:, bvh.index(self.to)]
        return (1.0 - self.t) * a + self.t * b


# -- the matcher ---------------------------------------------------------------------------


class _Skeleton:
    """A BVH hierarchy with parsed names, depths and children, for the matcher."""

    def __init__(self, bvh: BVH) -> None:
        self.bvh = bvh
        self.names = bvh.joint_names
        self.parsed = [parse_joint_name(n) for n in self.names]
        self.parents = [int(p) for p in bvh.parents]
        self.depth = [0] * len(self.names)
        self.kids: list[list[int]] = [[] for _ in self.names]
        for j, p in enumerate(self.parents):
            if p >= 0:
                self.depth[j] = self.depth[p] + 1
                self.kids[p].append(j)

    def topmost(self, side: str | None, keys: set[str]) -> int | None:
        found = [
            j
            for j, n in enumerate(self.parsed)
            if n.side == side and n.key in keys and not self.bvh.is_end_site[j]
        ]
        return min(found, key=lambda j: (self.depth[j], j)) if found else None

    def up(self, j: int, keys: set[str]) -> int | None:
        """The nearest ancestor of ``j`` on the same side whose key is in ``keys``, else
        ``j``'s parent."""
        side = self.parsed[j].side
        a = self.parents[j]
        while a >= 0 and self.parsed[a].side == side:
            if self.parsed[a].key in keys:
                return a
            a = self.parents[a]
        p = self.parents[j]
        return p if p >= 0 else None

    def chain_end(self, j: int, choose) -> int | None:
        """Follow children from ``j`` (picking with ``choose``) down to a leaf."""
        if not self.kids[j]:
            return None
        while self.kids[j]:
            j = choose(self.kids[j])
        return j

    def path_from_root(self, j: int) -> list[int]:
        path = [j]
        while self.parents[path[-1]] >= 0:
            path.append(self.parents[path[-1]])
        return path[::-1]


def _pick_crown(sk: _Skeleton):
    def choose(kids: list[int]) -> int:
        plain = [
            c
            for c in kids
            if sk.parsed[c].side is None and not any(x in sk.parsed[c].key for x in _NOT_CROWN)
        ] or kids
        ends = [c for c in plain if sk.bvh.is_end_site[c] or "top" in sk.parsed[c].key]
        return (ends or plain)[0]

    return choose


def _pick_finger(sk: _Skeleton):
    def choose(kids: list[int]) -> int:
        middle = [c for c in kids if "middle" in sk.parsed[c].key]
        other = [c for c in kids if not any(x in sk.parsed[c].key for x in _SIDE_FINGERS)]
        return (middle or other or kids)[0]

    return choose


def _pick_toe(sk: _Skeleton):
    def choose(kids: list[int]) -> int:
        toes = [c for c in kids if any(x in sk.parsed[c].key for x in ("toe", "ball"))]
        return (toes or kids)[0]

    return choose


def _arc_params(chain_pos: FloatArray, targets: FloatArray) -> tuple[float, FloatArray]:
    """Median arc-length parameter of the chain point nearest ``targets``.

    Parameters
    ----------
    chain_pos : (F, K, 3) float array
        Positions of the chain's joints.
    targets : (F, 3) float array

    Returns
    -------
    s : float
        The median over frames of the arc length (from the chain's start) of the point
        of the chain nearest the target.
    lengths : (K - 1,) float array
        Median segment lengths.
    """
    a, b = chain_pos[:, :-1], chain_pos[:, 1:]
    d = b - a
    seg_len = np.linalg.norm(d, axis=-1)  # (F, K-1)
    denom = np.where(seg_len > 0, seg_len**2, 1.0)
    t = np.clip(np.einsum("fki,fki->fk", targets[:, None] - a, d) / denom, 0.0, 1.0)
    dist = np.linalg.norm(a + t[..., None] * d - targets[:, None], axis=-1)
    k = np.argmin(dist, axis=1)
    rows = np.arange(len(k))
    cum = np.concatenate([np.zeros((len(k), 1)), np.cumsum(seg_len, axis=1)], axis=1)
    s = cum[rows, k] + t[rows, k] * seg_len[rows, k]
    return float(np.median(s)), np.median(seg_len, axis=0)


def _source_at(chain: list[str], lengths: FloatArray, s: float) -> JointSource:
    """The chain point at arc length ``s``, as a joint or a blend of two."""
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    s = float(np.clip(s, 0.0, cum[-1]))
    for i, length in enumerate(lengths):
        if length > 0 and s <= cum[i + 1] + 1e-12:
            t = round(float((s - cum[i]) / length), 4)
            if t <= 1e-3:
                return JointSource(chain[i])
            if t >= 1 - 1e-3:
                return JointSource(chain[i + 1])
            return JointSource(chain[i], chain[i + 1], t)
    return JointSource(chain[-1])


def map_skeleton(
    bvh: BVH,
    positions: FloatArray,
    user: Mapping[str, JointSource | None] | None = None,
) -> dict[str, JointSource]:
    """Map a BVH skeleton onto the canonical joints.

    Parameters
    ----------
    bvh : BVH
        The skeleton.
    positions : (F, J, 3) float array
        World positions of its joints (from :meth:`BVH.forward_kinematics`), used to
        place the centre joints; any rigid change of axes gives the same mapping.
    user : mapping of str to JointSource or None, optional
        Entries that override the matcher (see :func:`read_mapping`); ``None`` leaves an
        extra joint unmapped.

    Returns
    -------
    dict of str to JointSource
        Every joint of :data:`~charanim.skeleton.JOINTS` and the
        :data:`~charanim.skeleton.EXTRA_JOINTS` that could be mapped, in that order.

    Raises
    ------
    SkeletonMappingError
        If a canonical joint cannot be mapped, or a user entry names a joint the file
        lacks; the message lists the file's joint names.
    """
    user = dict(user or {})
    for canonical, src in user.items():
        if canonical not in ALL_JOINTS:
            raise SkeletonMappingError(f"{bvh.name}: unknown canonical joint '{canonical}'")
        for name in (src.joint, src.to) if src is not None else ():
            if name is not None and name not in bvh.joint_names:
                raise SkeletonMappingError(
                    f"{bvh.name}: the mapping puts {canonical} at '{name}', which is not a "
                    f"joint of the file (joints: {', '.join(bvh.joint_names)})"
                )
    sk = _Skeleton(bvh)
    names = sk.names
    found: dict[str, JointSource] = {}

    def put(canonical: str, make) -> None:
        if canonical in user:
            if user[canonical] is not None:
                found[canonical] = user[canonical]
            return
        src = make()
        if src is not None:
            found[canonical] = src

    def joint(j: int | None) -> JointSource | None:
        return None if j is None else JointSource(names[j])

    def base(canonical: str) -> int | None:
        src = found.get(canonical)
        return None if src is None else bvh.index(src.joint)

    shoulder_keys = _LIMB["upperarm"] | {"shoulder"}
    for side in ("l", "r"):
        put(f"{side}_wrist", lambda s=side: joint(sk.topmost(s, _LIMB["hand"])))
        put(f"{side}_elbow", lambda s=side: _up_from(sk, base(f"{s}_wrist"), _LIMB["forearm"]))
        put(f"{side}_shoulder", lambda s=side: _up_from(sk, base(f"{s}_elbow"), shoulder_keys))
        put(f"{side}_ankle", lambda s=side: joint(sk.topmost(s, _LIMB["foot"])))
        put(f"{side}_knee", lambda s=side: _up_from(sk, base(f"{s}_ankle"), _LIMB["shin"]))
        put(f"{side}_hip", lambda s=side: _up_from(sk, base(f"{s}_knee"), _LIMB["thigh"]))
        put(f"{side}_hand", lambda s=side: _end_from(sk, base(f"{s}_wrist"), _pick_finger(sk)))
        put(f"{side}_toe", lambda s=side: _end_from(sk, base(f"{s}_ankle"), _pick_toe(sk)))

    head_joint = sk.topmost(None, _CENTRE["head"])
    put("head_top", lambda: _end_from(sk, head_joint, _pick_crown(sk)))

    def head() -> JointSource | None:
        if head_joint is None:
            return None
        top = found.get("head_top")
        if top is None or top.to is not None:
            return JointSource(names[head_joint])
        return JointSource(names[head_joint], top.joint, 0.5)

    put("head", head)

    def pelvis() -> JointSource | None:
        lh, rh = found.get("l_hip"), found.get("r_hip")
        if lh is None or rh is None or lh.to is not None or rh.to is not None:
            roots = [j for j, p in enumerate(sk.parents) if p < 0]
            return JointSource(names[roots[0]])
        return JointSource(lh.joint, rh.joint, 0.5)

    put("pelvis", pelvis)
    _put_trunk(sk, positions, found, put)

    missing = [j for j in JOINTS if j not in found]
    if missing:
        raise SkeletonMappingError(
            f"{bvh.name}: cannot map canonical joint(s) {', '.join(missing)} onto the BVH "
            f"skeleton (joints: {', '.join(n for n in names if '/End' not in n)}); "
            "pass a mapping file to say where they are"
        )
    return {j: found[j] for j in ALL_JOINTS if j in found}


def _up_from(sk: _Skeleton, j: int | None, keys: set[str]) -> JointSource | None:
    if j is None:
        return None
    a = sk.up(j, keys)
    return None if a is None else JointSource(sk.names[a])


def _end_from(sk: _Skeleton, j: int | None, choose) -> JointSource | None:
    if j is None:
        return None
    end = sk.chain_end(j, choose)
    return None if end is None else JointSource(sk.names[end])


def _put_trunk(sk: _Skeleton, positions: FloatArray, found: dict[str, JointSource], put) -> None:
    """Place ``neck`` and ``spine`` on the root-to-head chain (see the module docstring)."""
    bvh = sk.bvh
    head = found.get("head")
    ready = head is not None and all(k in found for k in ("l_shoulder", "r_shoulder", "pelvis"))
    if not ready:
        put("neck", lambda: None)
        put("spine", lambda: None)
        return
    path = sk.path_from_root(bvh.index(head.joint))
    chain = [sk.names[j] for j in path]
    chain_pos = positions[:, path]
    if len(path) < 2:
        put("neck", lambda: None)
        put("spine", lambda: None)
        return
    shoulders = 0.5 * (
        found["l_shoulder"].evaluate(bvh, positions) + found["r_shoulder"].evaluate(bvh, positions)
    )
    s_neck, lengths = _arc_params(chain_pos, shoulders)
    put("neck", lambda: _source_at(chain, lengths, s_neck))
    s_pelvis, _ = _arc_params(chain_pos, found["pelvis"].evaluate(bvh, positions))
    put("spine", lambda: _source_at(chain, lengths, 0.5 * (s_pelvis + s_neck)))


def evaluate_mapping(
    mapping: Mapping[str, JointSource], bvh: BVH, positions: FloatArray
) -> tuple[FloatArray, dict[str, FloatArray]]:
    """Canonical joint positions from BVH joint positions.

    Parameters
    ----------
    mapping : mapping of str to JointSource
        As returned by :func:`map_skeleton`.
    bvh : BVH
    positions : (F, J, 3) float array
        World positions of the BVH joints.

    Returns
    -------
    joints : (F, len(JOINTS), 3) float array
        In :data:`~charanim.skeleton.JOINTS` order.
    extras : dict of str to (F, 3) float array
        The mapped :data:`~charanim.skeleton.EXTRA_JOINTS`.
    """
    joints = np.stack([mapping[j].evaluate(bvh, positions) for j in JOINTS], axis=1)
    extras = {j: mapping[j].evaluate(bvh, positions) for j in EXTRA_JOINTS if j in mapping}
    return joints, extras


# -- mapping files -------------------------------------------------------------------------


def read_mapping(
    source: str | os.PathLike[str] | Mapping[str, Any],
) -> dict[str, JointSource | None]:
    """Read a user mapping: a JSON file or an already-loaded document.

    Parameters
    ----------
    source : path or mapping
        A ``charanim.mapping/1`` JSON file (see the module docstring), the same document
        as a dict, or just its ``joints`` dict.

    Returns
    -------
    dict of str to JointSource or None
        Canonical joint -> where it sits (None: leave unmapped).

    Raises
    ------
    SkeletonMappingError
        If the file cannot be read or is malformed.
    """
    if isinstance(source, Mapping):
        where = "mapping"
        doc: Any = source
    else:
        path = Path(source)
        where = path.name
        try:
            if path.stat().st_size > MAX_MAPPING_BYTES:
                raise SkeletonMappingError(f"{where}: larger than {MAX_MAPPING_BYTES} bytes")
            doc = json.loads(
                path.read_text(encoding="utf-8"), parse_int=_short_int, parse_float=_short_float
            )
        except _LongNumberError as e:
            raise SkeletonMappingError(
                f"{where}: a number of {len(e.args[0])} characters (at most {MAX_NUMBER_CHARS})"
            ) from None
        except OSError as e:
            raise SkeletonMappingError(f"{where}: cannot read {path}: {e.strerror or e}") from None
        except RecursionError:
            raise SkeletonMappingError(f"{where}: nested too deeply to be a mapping") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise SkeletonMappingError(f"{where}: not valid JSON ({e})") from None
    if not isinstance(doc, Mapping):
        raise SkeletonMappingError(f"{where}: expected a JSON object")
    if "format" in doc or "joints" in doc:
        if doc.get("format") != MAPPING_FORMAT:
            raise SkeletonMappingError(
                f"{where}: format must be '{MAPPING_FORMAT}', found {doc.get('format')!r}"
            )
        joints = doc.get("joints")
        if not isinstance(joints, Mapping):
            raise SkeletonMappingError(f"{where}: 'joints' must be an object")
    else:
        joints = doc
    unknown = [k for k in joints if k not in ALL_JOINTS]
    if unknown:
        raise SkeletonMappingError(
            f"{where}: unknown canonical joint(s) {', '.join(map(str, unknown))} "
            f"(known: {', '.join(ALL_JOINTS)})"
        )
    out: dict[str, JointSource | None] = {}
    for canonical, entry in joints.items():
        out[canonical] = _entry(entry, f"{where}: {canonical}")
        if out[canonical] is None and canonical in JOINTS:
            raise SkeletonMappingError(
                f"{where}: {canonical} is a required joint and cannot be null"
            )
    return out


def _entry(entry: Any, where: str) -> JointSource | None:
    if entry is None:
        return None
    if isinstance(entry, str) and entry:
        return JointSource(entry)
    if isinstance(entry, Mapping) and set(entry) == {"from", "to", "t"}:
        a, b, t = entry["from"], entry["to"], entry["t"]
        ok_t = isinstance(t, int | float) and not isinstance(t, bool) and 0.0 <= t <= 1.0
        if isinstance(a, str) and isinstance(b, str) and a and b and ok_t:
            return JointSource(a, b, float(t))
    raise SkeletonMappingError(
        f'{where}: expected a BVH joint name, null or {{"from": joint, "to": joint, '
        f'"t": 0..1}}, found {json.dumps(entry)[:80]}'
    )


def mapping_document(mapping: Mapping[str, JointSource]) -> dict[str, Any]:
    """The ``charanim.mapping/1`` document of a mapping (to save and edit as JSON)."""
    return {"format": MAPPING_FORMAT, "joints": {k: v.to_json() for k, v in mapping.items()}}


__all__ = [
    "MAPPING_FORMAT",
    "JointName",
    "JointSource",
    "evaluate_mapping",
    "map_skeleton",
    "mapping_document",
    "parse_joint_name",
    "read_mapping",
]
