"""The fidelity benchmark: synthetic ground truth for the camera fit and for ASAP vs ARAP.

* :mod:`~charanim.fidelity.body`: an inflated body (capsules and ellipsoids) around a pose;
* :mod:`~charanim.fidelity.raycast`: its exact ray casting through a pinhole camera;
* :mod:`~charanim.fidelity.scene`: a ground-truth scene -- the shaded start picture, its
  mask and exact 2D joints, and the exact silhouette of every later frame;
"""
