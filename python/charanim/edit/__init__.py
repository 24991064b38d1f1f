"""The joint editor (paper §4, Fig. 2): place the skeleton on a picture in the browser, fit the
camera and start pose, preview the motion, save the joints.

``charanim edit PICTURE`` serves a page on 127.0.0.1 (:mod:`charanim.edit.server`) over one
:class:`~charanim.edit.session.EditSession`; the page itself is plain HTML, JavaScript and CSS
in ``charanim/edit/static`` (no build step, nothing fetched from elsewhere).

* :func:`open_session` / :class:`EditSession`: the picture, the joints file, the edit state;
* :class:`EditServer`: the HTTP server and its JSON API;
* :func:`initial_joints`: the standing skeleton a picture without joints starts from;
* :class:`PreviewJob`: a short animation made in a worker thread.
"""

from __future__ import annotations

from charanim.edit.initial import initial_joints
from charanim.edit.preview import PreviewJob
from charanim.edit.server import DEFAULT_HOST, MAX_BODY, EditServer
from charanim.edit.session import EditSession, FileConflict, open_session

__all__ = [
    "DEFAULT_HOST",
    "MAX_BODY",
    "EditServer",
    "EditSession",
    "FileConflict",
    "PreviewJob",
    "initial_joints",
    "open_session",
]
