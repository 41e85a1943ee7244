"""The pilot's web server: the page, the JSON API and the websocket (Starlette, served by uvicorn).

Routes (``docs/pilot.md`` documents the messages):

- ``GET /``: the page (``static/index.html``, shipped in the package; its script and style under
  ``/static/``);
- ``GET /api/state``: the state of the last tick (JSON);
- ``GET /api/hello``: the session's mission, cluster and fixed world (what a page is told first);
- ``POST /api/estop`` with ``{"on": true|false}``: engage or release the e-stop;
- ``/ws``: the websocket: ``hello`` and then every tick's ``state`` to the page; ``heartbeat``,
  ``input``, ``estop``, ``mode``, ``speed``, ``claim`` (and ``replay``) from it.

A request must name this server in its ``Host``: one of ``hosts``, the names it is reached by (on a
loopback address: ``localhost``, ``127.0.0.1`` and ``[::1]``; see
:func:`~clusterspace.pilot.command.served_names`); any other gets 400. A page of another site that made
its own name resolve to 127.0.0.1 (DNS rebinding) sends its own name, and is refused. With a
``token`` (the server is bound to a non-loopback address, and reached by any name), the API and the
websocket need it as ``?token=...`` or ``Authorization: Bearer ...``; a request without it gets 401 (the
websocket is closed with 1008). So does a request that a page of another site sends (its ``Origin`` is not
this server).
Each page receives every state through a queue of one: a slow page skips states instead of delaying the
others.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import secrets
import threading
from collections.abc import AsyncIterator, Awaitable, Callable, Mapping, Sequence
from importlib import resources
from typing import Any, Protocol
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import ClientDisconnect, HTTPConnection, Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from clusterspace.pilot.drivers import Publish
from clusterspace.pilot.session import MessageError

__all__ = ["MAX_MESSAGE", "Cockpit", "create_app", "parse"]

#: Largest websocket message or request body taken from a page (characters, bytes).
MAX_MESSAGE = 4096


class Cockpit(Protocol):
    """What the server serves: a live :class:`~clusterspace.pilot.session.Pilot` or a
    :class:`~clusterspace.pilot.replay.Replay`."""

    def hello(self, client: int) -> dict[str, Any]: ...
    def connect(self) -> int: ...
    def disconnect(self, client: int) -> None: ...
    def handle(self, client: int, message: object) -> dict[str, Any] | None: ...
    def reject(self, error: MessageError) -> dict[str, Any]: ...
    def snapshot(self) -> dict[str, Any]: ...
    def set_estop(self, on: bool) -> None: ...


class Hub:
    """The connected pages' outboxes; :meth:`publish` may be called from any thread."""

    def __init__(self) -> None:
        self.loop: asyncio.AbstractEventLoop | None = None
        self.outboxes: dict[int, asyncio.Queue[str]] = {}

    def publish(self, state: dict[str, Any]) -> None:
        loop = self.loop
        if loop is not None and not loop.is_closed():
            text = json.dumps(state, allow_nan=False)
            with contextlib.suppress(RuntimeError):   # the loop closed meanwhile
                loop.call_soon_threadsafe(self._put, text)

    def _put(self, text: str) -> None:
        for box in self.outboxes.values():
            if box.full():
                box.get_nowait()   # the page has not taken the last state: it gets this one instead
            box.put_nowait(text)


def _same_origin(connection: HTTPConnection) -> bool:
    """Whether a request comes from this server's own page, or from no page at all (a script): a browser
    names the page that opened a websocket or sent a POST in ``Origin``, and another site's page must not
    drive the robots (websockets are not held back by the browser's same-origin policy)."""
    origin = connection.headers.get("origin")
    if origin is None:
        return True
    return urlsplit(origin).netloc.lower() == connection.headers.get("host", "").lower()


def _authorized(connection: HTTPConnection, token: str | None) -> bool:
    if not _same_origin(connection):
        return False
    if token is None:
        return True
    given = connection.query_params.get("token", "")
    header = connection.headers.get("authorization", "")
    if header.lower().startswith("bearer "):
        given = header[7:].strip()
    return secrets.compare_digest(given.encode(), token.encode())


def create_app(cockpit: Cockpit, *, hosts: Sequence[str], token: str | None = None,
               driver: Callable[[Publish, threading.Event], None] | None = None,
               on_exit: Callable[[BaseException | None], None] | None = None) -> Starlette:
    """The web app of ``cockpit``, answering requests whose ``Host`` is one of ``hosts`` (``"*"``: any;
    then give a ``token``). ``driver(publish, stop)`` runs the session's ticks in a thread from start-up
    until ``stop`` is set at shut-down; ``on_exit(error)`` is called when it returns (with what it
    raised)."""
    if "*" in hosts and token is None:
        raise ValueError("a server that answers any Host needs a token")
    hub = Hub()
    page = resources.files("clusterspace.pilot").joinpath("static/index.html").read_text(encoding="utf-8")

    def denied() -> JSONResponse:
        return JSONResponse({"error": "refused: another site's page, or no token (open the URL the pilot "
                                      "printed)"}, status_code=401)

    async def index(request: Request) -> Response:
        return HTMLResponse(page, headers={"Cache-Control": "no-store"})

    def api(answer: Callable[[], dict[str, Any]]) -> Callable[[Request], Awaitable[Response]]:
        """A ``GET`` of the API that answers with ``answer()``."""
        async def endpoint(request: Request) -> Response:
            return JSONResponse(answer()) if _authorized(request, token) else denied()

        return endpoint

    async def estop(request: Request) -> Response:
        if not _authorized(request, token):
            return denied()
        try:
            body = parse(await _body(request))
        except MessageError as exc:
            return JSONResponse(cockpit.reject(exc), status_code=413 if exc.kind == "size" else 400)
        except ClientDisconnect:   # the client went away mid-request: nobody to answer
            return Response(status_code=400)
        on = body.get("on") if isinstance(body, dict) else None
        if not isinstance(body, dict) or set(body) != {"on"} or not isinstance(on, bool):
            error = MessageError("format", 'expected {"on": true} or {"on": false}')
            return JSONResponse(cockpit.reject(error), status_code=400)
        try:
            cockpit.set_estop(on)
        except MessageError as exc:
            return JSONResponse(cockpit.reject(exc), status_code=409)
        return JSONResponse({"estop": on})

    async def socket(websocket: WebSocket) -> None:
        if not _authorized(websocket, token):
            await websocket.close(code=1008)
            return
        await websocket.accept()
        client = cockpit.connect()
        box: asyncio.Queue[str] = asyncio.Queue(maxsize=1)
        hub.outboxes[client] = box

        async def send() -> None:
            while True:
                await websocket.send_text(await box.get())

        sender = asyncio.create_task(send())
        try:
            await websocket.send_json(cockpit.hello(client))
            last = cockpit.snapshot()
            if last:
                await websocket.send_text(json.dumps(last, allow_nan=False))
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    break
                reply = _reply(cockpit, client, message)
                if reply is not None:
                    await websocket.send_json(reply)
        except WebSocketDisconnect:
            pass
        finally:
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError):
                await sender
            hub.outboxes.pop(client, None)
            cockpit.disconnect(client)

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        hub.loop = asyncio.get_running_loop()
        stop = threading.Event()
        thread = None
        if driver is not None:
            def run() -> None:
                error: BaseException | None = None
                try:
                    driver(hub.publish, stop)
                except BaseException as exc:  # reported by on_exit; the server must still shut down
                    error = exc
                if on_exit is not None:
                    on_exit(error)

            thread = threading.Thread(target=run, name="clusterspace-pilot-ticks", daemon=True)
            thread.start()
        try:
            yield
        finally:
            stop.set()
            if thread is not None:
                thread.join(timeout=10)
            hub.loop = None

    return Starlette(routes=[
        Route("/", index), Route("/api/state", api(cockpit.snapshot)),
        Route("/api/hello", api(lambda: cockpit.hello(0))),
        Route("/api/estop", estop, methods=["POST"]), WebSocketRoute("/ws", socket),
        Mount("/static", StaticFiles(packages=[("clusterspace.pilot", "static")]), name="static"),
    ], lifespan=lifespan, middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=list(hosts),
                                                 www_redirect=False)])


async def _body(request: Request) -> bytes:
    """A request's body, refused (MessageError, kind ``size``) beyond :data:`MAX_MESSAGE` bytes."""
    body = b""
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_MESSAGE:
            raise MessageError("size", f"a request body is at most {MAX_MESSAGE} bytes")
    return body


def _reply(cockpit: Cockpit, client: int, message: Mapping[str, Any]) -> dict[str, Any] | None:
    """The reply to one websocket frame of ``client`` (text JSON; anything else is refused)."""
    text = message.get("text")
    if text is None:
        return cockpit.reject(MessageError("format", "messages are JSON text frames, not binary"))
    if len(text) > MAX_MESSAGE:
        return cockpit.reject(MessageError("size", f"a message is at most {MAX_MESSAGE} characters, "
                                           f"got {len(text)}"))
    try:
        parsed = parse(text)
    except MessageError as exc:
        return cockpit.reject(exc)
    return cockpit.handle(client, parsed)


def parse(text: str | bytes) -> object:
    """A page's JSON, or MessageError (kind ``json``) saying why not: NaN and Infinity are refused (JSON
    has no such numbers), so are integers of more than :data:`MAX_DIGITS` digits and nesting deeper than
    Python's parser goes."""
    try:
        return json.loads(text, parse_constant=_no_constant, parse_int=_integer)
    except RecursionError:
        raise MessageError("json", "not JSON this server takes: nested too deeply") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise MessageError("json", f"not JSON: {exc}") from None


#: The most digits an integer in a page's message may have (an axis is in [-1, 1], a time in seconds).
MAX_DIGITS = 18


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number JSON allows")


def _integer(digits: str) -> int:
    if len(digits.lstrip("-")) > MAX_DIGITS:
        raise ValueError(f"an integer of {len(digits.lstrip('-'))} digits (at most {MAX_DIGITS})")
    return int(digits)
