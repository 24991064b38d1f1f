"""Helpers of the editor tests: a copy of a bundled character in a temporary folder, the
running editor, and an HTTP client that sends paths exactly as given."""

from __future__ import annotations

import http.client
import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from charanim import data
from charanim.edit import EditServer, EditSession
from charanim.edit.server import TOKEN_HEADER


@dataclass
class Editor:
    """A running editor: its server, session and files."""

    server: EditServer
    session: EditSession
    folder: Path
    picture: Path
    joints: Path
    mask: Path

    @property
    def url(self) -> str:
        return self.server.url

    @property
    def port(self) -> int:
        return int(self.server.server_address[1])

    def request(
        self,
        method: str,
        path: str,
        body: Any = None,
        *,
        raw: bytes | None = None,
        headers: dict[str, str] | None = None,
    ) -> tuple[int, Any, dict[str, str]]:
        """One request; returns ``(status, parsed JSON or bytes, headers)``. Requests that
        change something carry the session's token, as the page's do, unless ``headers``
        names the token header itself."""
        sent = {} if method in ("GET", "HEAD") else {TOKEN_HEADER: self.session.token}
        sent.update(headers or {})
        return http_request(self.port, method, path, body, raw=raw, headers=sent)

    def state(self) -> dict[str, Any]:
        status, doc, _ = self.request("GET", "/api/session")
        assert status == 200
        return doc["state"]


def http_request(
    port: int,
    method: str,
    path: str,
    body: Any = None,
    *,
    raw: bytes | None = None,
    headers: dict[str, str] | None = None,
    host: str = "127.0.0.1",
) -> tuple[int, Any, dict[str, str]]:
    """Send one request to ``host:port`` exactly as given (no URL normalisation)."""
    conn = http.client.HTTPConnection(host, port, timeout=120)
    try:
        sent = {"Content-Type": "application/json"} if body is not None or raw else {}
        sent.update(headers or {})
        payload = raw if raw is not None else None if body is None else json.dumps(body).encode()
        conn.putrequest(method, path, skip_host="Host" in sent, skip_accept_encoding=True)
        for key, value in sent.items():
            conn.putheader(key, value)
        if payload is not None and "Content-Length" not in sent:
            conn.putheader("Content-Length", str(len(payload)))
        conn.endheaders()
        if payload:
            conn.send(payload)
        response = conn.getresponse()
        content = response.read()
        got = {k.lower(): v for k, v in response.getheaders()}
        if got.get("content-type", "").startswith("application/json"):
            return response.status, json.loads(content), got
        return response.status, content, got
    finally:
        conn.close()


def copy_character(folder: Path, name: str = data.DEFAULT_CHARACTER) -> tuple[Path, Path, Path]:
    """Copy a bundled character's picture, joints and mask into ``folder`` as
    ``drawing.png``, ``drawing.joints.json`` and ``drawing.mask.png``."""
    src = data.character_dir(name)
    picture = folder / "drawing.png"
    joints = folder / "drawing.joints.json"
    mask = folder / "drawing.mask.png"
    shutil.copy(data.character_picture(name), picture)
    shutil.copy(data.character_joints(name), joints)
    shutil.copy(src / "mask.png", mask)
    return picture, joints, mask


__all__ = ["Editor", "copy_character", "http_request"]
