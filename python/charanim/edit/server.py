"""The editor's local web server: the page and a small JSON API over one :class:`EditSession`.

Standard library only (:class:`http.server.ThreadingHTTPServer`). Routes are matched
exactly, so no URL reaches a file the session does not hold: the page's three static files,
the picture, and the latest preview video.

==========================  ======  =====================================================
``/``                       GET     the editor page (``static/index.html``)
``/static/NAME``            GET     ``editor.js``, ``editor.css``
``/api/session``            GET     everything the page shows (a reload restores from it)
``/api/picture``            GET     the picture
``/api/state``              PUT     keep the edit state (joints, inactive, clip, fov)
``/api/fit``                POST    fit the camera and start pose for a state (paper §5)
``/api/save``               POST    write the joints file (409 to ask before overwriting)
``/api/detect``             POST    detected joints, ``{"box": [x0, y0, x1, y1]}`` or
                                    ``{"point": [x, y]}`` (the person there) optional
``/api/motions``            POST    offer another BVH clip: ``{"path": FILE}``
``/api/preview``            POST    start a preview; GET: its status
``/api/preview/video``      GET     the finished preview (WebM)
==========================  ======  =====================================================

Requests with a body must be ``application/json`` (which also makes a browser ask before a
foreign page can post to the server) and at most :data:`MAX_BODY` bytes, sent within
:data:`BODY_TIMEOUT` seconds; numbers that do not fit a float, ``NaN`` and nesting too deep
to read are refused with a message. Errors come back as ``{"error": message}`` with a 4xx
status. When bound to loopback, requests naming another host are refused (DNS rebinding).

Every request that changes something (POST, PUT) must carry the session's token
(:data:`TOKEN_HEADER`), which the page finds in its own ``<meta name="charanim-token">``: a
page from another site cannot read it, so it cannot save or fit through the user's browser.
An ``Origin`` header, when a browser sends one, must moreover be this server's own.
"""

from __future__ import annotations

import functools
import hmac
import ipaddress
import json
import math
import sys
import threading
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any, Final
from urllib.parse import urlsplit

from charanim.edit.session import EditSession, FileConflict
from charanim.errors import CharanimError

#: Largest request body accepted, in bytes (a joints state is about 2 kB).
MAX_BODY: Final[int] = 64 * 1024

#: Bodies over :data:`MAX_BODY` up to this size are read (and dropped) before the refusal.
DRAIN_LIMIT: Final[int] = 4 * 1024 * 1024

#: The default address: loopback only.
DEFAULT_HOST: Final[str] = "127.0.0.1"

#: Seconds a request body may take to arrive before the connection is closed.
BODY_TIMEOUT: Final[float] = 10.0

#: Seconds a connection may stay idle (between requests, or sending its headers).
IDLE_TIMEOUT: Final[float] = 120.0

#: The header that carries the session's token on requests that change something.
TOKEN_HEADER: Final[str] = "X-Charanim-Token"

_TOKEN_META: Final[bytes] = b'<meta name="charanim-token" content="">'

_STATIC_TYPES: Final[dict[str, str]] = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
}

_CSP: Final[str] = (
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
    "media-src 'self'; connect-src 'self'; base-uri 'none'; form-action 'none'; "
    "frame-ancestors 'none'"
)


def static_files() -> dict[str, tuple[bytes, str]]:
    """The page's files by URL path, read once from ``charanim/edit/static``."""
    folder = resources.files("charanim.edit") / "static"
    out: dict[str, tuple[bytes, str]] = {}
    for entry in folder.iterdir():
        kind = _STATIC_TYPES.get(Path(entry.name).suffix)
        if kind is not None and entry.is_file():
            out[f"/static/{entry.name}"] = (entry.read_bytes(), kind)
    out["/"] = out["/static/index.html"]
    return out


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address) is this machine only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class HTTPError(Exception):
    """A request refused with ``status`` and a message for the page."""

    def __init__(self, status: HTTPStatus, message: str) -> None:
        super().__init__(message)
        self.status = status


class _ClientGone(Exception):
    """The client closed the connection before its request was complete: nobody to answer."""


class _BadNumber(ValueError):
    """A number in a request body that no float holds."""


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _BadNumber(text)
    return value


def _int(text: str) -> int:
    if len(text.lstrip("-")) > 308:  # beyond any float: no coordinate or angle
        raise _BadNumber(text)
    return int(text)


def _no_constant(text: str) -> float:
    raise _BadNumber(text)


def _parse_json(raw: bytes) -> Any:
    """A request body's JSON; an :class:`HTTPError` (400) with a message for anything else."""
    try:
        return json.loads(
            raw.decode("utf-8"), parse_float=_finite, parse_int=_int, parse_constant=_no_constant
        )
    except UnicodeDecodeError:
        raise HTTPError(HTTPStatus.BAD_REQUEST, "the request body is not UTF-8") from None
    except _BadNumber as exc:
        shown = str(exc) if len(str(exc)) <= 24 else f"{str(exc)[:20]}..."
        raise HTTPError(
            HTTPStatus.BAD_REQUEST, f"the request body holds a number out of range: {shown}"
        ) from None
    except json.JSONDecodeError as exc:
        raise HTTPError(
            HTTPStatus.BAD_REQUEST, f"the request body is not valid JSON: {exc}"
        ) from None
    except RecursionError:
        raise HTTPError(HTTPStatus.BAD_REQUEST, "the request body is nested too deeply") from None


class EditServer(ThreadingHTTPServer):
    """The HTTP server of one editing session.

    Parameters
    ----------
    session : EditSession
    host : str
        Address to bind (default :data:`DEFAULT_HOST`).
    port : int
        Port (0: a free one; see :attr:`url`).
    log : callable, optional
        Called with one line per request (default: quiet).
    body_timeout : float
        Seconds a request body may take to arrive (default :data:`BODY_TIMEOUT`).
    idle_timeout : float
        Seconds a connection may stay idle (default :data:`IDLE_TIMEOUT`).
    """

    daemon_threads = True
    allow_reuse_address = True

    def __init__(
        self,
        session: EditSession,
        host: str = DEFAULT_HOST,
        port: int = 0,
        log: Callable[[str], None] | None = None,
        *,
        body_timeout: float = BODY_TIMEOUT,
        idle_timeout: float = IDLE_TIMEOUT,
    ) -> None:
        self.session = session
        self.static = static_files()
        # The page carries the session's token (see the module docstring).
        meta = _TOKEN_META.replace(b'content=""', f'content="{session.token}"'.encode())
        for path, (body, kind) in self.static.items():
            if kind.startswith("text/html"):
                self.static[path] = (body.replace(_TOKEN_META, meta), kind)
        self.log = log
        self.loopback = is_loopback(host)
        self.body_timeout = float(body_timeout)
        self.idle_timeout = float(idle_timeout)
        super().__init__((host, port), EditHandler)

    def handle_error(self, request: Any, client_address: Any) -> None:
        """A client that goes away mid-request is no error of the server's: only other
        exceptions are printed (with their traceback, as bugs)."""
        exc = sys.exc_info()[1]
        if isinstance(exc, ConnectionError | TimeoutError):
            return
        super().handle_error(request, client_address)

    @property
    def url(self) -> str:
        """The page's address, e.g. ``http://127.0.0.1:8123/``."""
        host, port = str(self.server_address[0]), int(self.server_address[1])
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{port}/"

    def start(self) -> threading.Thread:
        """Serve in a daemon thread (tests); stop with :meth:`stop`."""
        thread = threading.Thread(
            target=self.serve_forever, args=(0.05,), name="charanim-edit", daemon=True
        )
        thread.start()
        return thread

    def stop(self) -> None:
        """Stop serving, close the socket and clean the session up."""
        self.shutdown()
        self.server_close()
        self.session.close()


class EditHandler(BaseHTTPRequestHandler):
    """Routes one request to the session (see the module docstring)."""

    server: EditServer
    protocol_version = "HTTP/1.1"
    server_version = "charanim-edit"

    # -- plumbing -------------------------------------------------------------------------

    def setup(self) -> None:
        self.timeout = self.server.idle_timeout
        super().setup()

    def log_message(self, format: str, *args: Any) -> None:
        if self.server.log is not None:
            self.server.log(f"{self.address_string()} {format % args}")

    def _send(
        self,
        status: HTTPStatus,
        body: bytes,
        kind: str,
        extra: dict[str, str] | None = None,
    ) -> None:
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Content-Security-Policy", _CSP)
        self.send_header("Referrer-Policy", "no-referrer")
        for key, value in (extra or {"Cache-Control": "no-store"}).items():
            self.send_header(key, value)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: HTTPStatus, doc: Any) -> None:
        body = json.dumps(doc, allow_nan=False).encode("utf-8")
        self._send(status, body, "application/json; charset=utf-8")

    def _error(self, status: HTTPStatus, message: str) -> None:
        self._json(status, {"error": message, "status": int(status)})

    def _check_host(self) -> None:
        if not self.server.loopback:
            return
        host = self.headers.get("Host", "")
        name = urlsplit(f"//{host}").hostname or ""
        if not is_loopback(name):
            raise HTTPError(
                HTTPStatus.FORBIDDEN, f"this editor answers requests for localhost only, not {host}"
            )

    def _check_token(self) -> None:
        """Requests that change something come from the page itself (module docstring)."""
        if self.command in ("GET", "HEAD"):
            return
        origin = self.headers.get("Origin")
        if origin is not None and origin != "null":
            parts = urlsplit(origin)
            host = self.headers.get("Host", "")
            if parts.scheme != "http" or parts.netloc.lower() != host.lower():
                raise HTTPError(
                    HTTPStatus.FORBIDDEN,
                    f"a page from {origin[:100]} may not change this editing session",
                )
        token = self.headers.get(TOKEN_HEADER, "")
        if not hmac.compare_digest(token.encode(), self.server.session.token.encode()):
            raise HTTPError(
                HTTPStatus.FORBIDDEN,
                f"the request has no valid {TOKEN_HEADER}: only the editor's own page may "
                "change the session (reload it)",
            )

    def _read(self, n: int) -> bytes:
        """Up to ``n`` bytes of the body, within the server's body timeout."""
        self.connection.settimeout(self.server.body_timeout)
        try:
            return self.rfile.read(n)
        except TimeoutError:
            self.close_connection = True
            raise HTTPError(
                HTTPStatus.REQUEST_TIMEOUT,
                f"the request body did not arrive within {self.server.body_timeout:g} s",
            ) from None
        finally:
            self.connection.settimeout(self.timeout)

    def _body(self) -> Any:
        if self.headers.get("Transfer-Encoding"):
            self.close_connection = True
            raise HTTPError(HTTPStatus.LENGTH_REQUIRED, "send the body with a Content-Length")
        length_text = self.headers.get("Content-Length")
        if length_text is None:
            raise HTTPError(HTTPStatus.LENGTH_REQUIRED, "the request has no Content-Length")
        try:
            length = int(length_text)
            if length < 0:
                raise ValueError
        except ValueError:
            self.close_connection = True
            raise HTTPError(HTTPStatus.BAD_REQUEST, f"bad Content-Length {length_text!r}") from None
        if length > MAX_BODY:
            # A moderately large body is read and dropped, so that the client gets to read
            # the answer; a larger one is left unread and the connection closed.
            remaining = length if length <= DRAIN_LIMIT else 0
            while remaining > 0:
                chunk = self._read(min(remaining, 65536))
                if not chunk:
                    break
                remaining -= len(chunk)
            self.close_connection = True
            raise HTTPError(
                HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                f"the request body is {length} bytes, over the limit of {MAX_BODY}",
            )
        raw = self._read(length)
        self._body_read = True
        if len(raw) < length:
            self.close_connection = True
            raise _ClientGone
        kind = self.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if kind != "application/json":
            raise HTTPError(
                HTTPStatus.UNSUPPORTED_MEDIA_TYPE,
                f"the body must be application/json, got {kind or 'no Content-Type'}",
            )
        return _parse_json(raw)

    def _dispatch(self, routes: dict[str, Callable[[], None]]) -> None:
        self._body_read = self.command in ("GET", "HEAD")
        try:
            self._answer(routes)
        except (_ClientGone, ConnectionError, TimeoutError):
            self.close_connection = True  # nobody left to answer

    def _answer(self, routes: dict[str, Callable[[], None]]) -> None:
        try:
            self._check_host()
            self._check_token()
            path = urlsplit(self.path).path
            route = routes.get(path)
            if route is None:
                known = self._all_paths()
                if path in known:
                    raise HTTPError(
                        HTTPStatus.METHOD_NOT_ALLOWED, f"{self.command} is not allowed on {path}"
                    )
                raise HTTPError(HTTPStatus.NOT_FOUND, f"nothing at {path}")
            route()
        except HTTPError as exc:
            if not self._body_read:
                self.close_connection = True  # its unread body must not pass for a request
            self._error(exc.status, str(exc))
        except FileConflict as exc:
            self._error(HTTPStatus.CONFLICT, str(exc))
        except CharanimError as exc:
            self._error(HTTPStatus.UNPROCESSABLE_ENTITY, str(exc))
        except (_ClientGone, ConnectionError, TimeoutError):
            raise
        except Exception as exc:  # a bug: answer it rather than drop the connection
            import traceback

            traceback.print_exc(file=sys.stderr)
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"{type(exc).__name__}: {exc}")

    def _all_paths(self) -> set[str]:
        return {*self.server.static, *self._get_routes(), *self._post_routes(), "/api/state"}

    # -- routes ---------------------------------------------------------------------------

    def _get_routes(self) -> dict[str, Callable[[], None]]:
        routes: dict[str, Callable[[], None]] = {
            "/api/session": lambda: self._json(HTTPStatus.OK, self.server.session.snapshot()),
            "/api/picture": self._picture,
            "/api/preview": lambda: self._json(
                HTTPStatus.OK, {"preview": self.server.session.preview_status()}
            ),
            "/api/preview/video": self._video,
        }
        for path in self.server.static:
            routes[path] = functools.partial(self._static, path)
        return routes

    def _post_routes(self) -> dict[str, Callable[[], None]]:
        s = self.server.session
        return {
            "/api/fit": lambda: self._json(HTTPStatus.OK, s.fit(self._body())),
            "/api/save": lambda: self._json(HTTPStatus.OK, s.save(self._body())),
            "/api/detect": lambda: self._json(HTTPStatus.OK, s.detect(self._body())),
            "/api/preview": lambda: self._json(
                HTTPStatus.ACCEPTED, {"preview": s.start_preview(self._body())}
            ),
            "/api/motions": self._add_motion,
            "/api/state": lambda: self._json(HTTPStatus.OK, s.set_state(self._body())),
        }

    def _static(self, path: str) -> None:
        body, kind = self.server.static[path]
        self._send(HTTPStatus.OK, body, kind, {"Cache-Control": "no-cache"})

    def _picture(self) -> None:
        s = self.server.session
        self._send(HTTPStatus.OK, s.picture_bytes, s.picture_type, {"Cache-Control": "no-cache"})

    def _video(self) -> None:
        video = self.server.session.preview_video()
        if video is None:
            raise HTTPError(HTTPStatus.NOT_FOUND, "no finished preview")
        self._send(HTTPStatus.OK, video.read_bytes(), "video/webm")

    def _add_motion(self) -> None:
        doc = self._body()
        if not isinstance(doc, dict) or not isinstance(doc.get("path"), str):
            raise HTTPError(HTTPStatus.BAD_REQUEST, 'send {"path": "CLIP.bvh"}')
        key = self.server.session.add_motion(doc["path"])
        self._json(HTTPStatus.OK, {"key": key, "motions": self.server.session.motion_list()})

    def do_GET(self) -> None:
        self._dispatch(self._get_routes())

    def do_HEAD(self) -> None:
        self._dispatch(self._get_routes())

    def do_POST(self) -> None:
        self._dispatch(self._post_routes())

    def do_PUT(self) -> None:
        s = self.server.session
        self._dispatch({"/api/state": lambda: self._json(HTTPStatus.OK, s.set_state(self._body()))})


__all__ = [
    "BODY_TIMEOUT",
    "DEFAULT_HOST",
    "IDLE_TIMEOUT",
    "MAX_BODY",
    "TOKEN_HEADER",
    "EditHandler",
    "EditServer",
    "is_loopback",
    "static_files",
]
