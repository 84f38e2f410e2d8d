"""The network API (``/api/v1``), its WebSocket stream, and the web app, over one robot host:
a `RobotHost` in this process, or (as `plugwork serve` runs it) a `LoopHost`, the door into
the loop's own process; both have the same desks and reads.

Every call but ``health`` needs the token (``Authorization: Bearer``, ``?token=``, or the
page's cookie); a WebSocket upgrade is also refused unless its Origin is this server's own
(WebSockets are not covered by CORS). The page, opened once with ``?token=``, keeps the
token in an HttpOnly, SameSite=Strict cookie and drops it from the address bar. Requests
for another host name, and bodies over service.guard.MAX_BODY, are refused before they
are read. Handlers never touch the robot: they hand the host a command and await it, so
a slow client or a slow request never holds the loop.
"""

from __future__ import annotations

import asyncio
import json
import secrets
from pathlib import Path
from typing import Annotated
from urllib.parse import urlsplit

from fastapi.exceptions import RequestValidationError
from fastapi import APIRouter, Depends, FastAPI, HTTPException, Query, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse, JSONResponse, PlainTextResponse, Response
from fastapi.staticfiles import StaticFiles

from .. import __version__
from ..drawing import PAPER_SHEETS
from ..errors import PlugworkError
from .host import RobotHost
from .modes import Refused
from .designs import read_task, shipped_tasks
from .guard import Guard, inline_script_hashes
from .schemas import (CatalogOut, DesignBuildRequest, DesignBuiltOut, DesignOut, DesignRequest, DesignTasksOut, DrawingOut,
                      DrawingProgress, DrawingRequest, DrawingRunOut, FrictionOut, GainsOut, GainsRequest, HandOut,
                      HandRequest, IdentificationOut, IdentificationRequest, ModeOut, ModeRequest, MountOut, MountRequest,
                      MoveOut, Ok, PointOut, PoseRequest, ReferenceRequest, RigModuleRequest, RobotOut, SheetOut, StateOut,
                      TeachOut, ToolOut, ToolRequest, UnitOut)

STATIC = Path(__file__).with_name("static")
#: the stream sends the state this often (Hz)
STREAM_HZ = 50.0
#: a stream late by up to this many periods (a busy machine) catches up, so that its rate
#: holds; later than that (a client that does not read) it starts again from now
CATCH_UP = 5
#: the chain tip a teaching, drawing or hand request acts on
Tip = Annotated[str | None, Query(max_length=64, description="a chain's tip frame (default: the first chain's)")]


_last: list = [None, None, None]  # (published state, its dict, its JSON): one encoding per state


def state_text(host: RobotHost) -> str:
    """The newest state as JSON text, encoded once however many clients read it."""
    s = host.state
    if _last[0] is not s:
        d = state_json(host)
        _last[:] = [s, d, json.dumps(d)]
    return _last[2]


def state_json(host: RobotHost) -> dict:
    """The published state as the API's JSON."""
    s = host.state
    if _last[0] is s:
        return _last[1]
    return {
        "mode": s.mode, "reason": s.reason, "time": s.time, "model_version": s.model_version,
        "q": s.q.tolist(), "v": s.v.tolist(), "tau": s.tau.tolist(),
        "tips": {name: {"position": p.tolist(), "rotation": R.tolist()} for name, (p, R) in s.tips.items()},
        "controller": {"mode": s.controller[0], "reason": s.controller[1], "fallbacks": s.controller[2],
                       "stiffness": list(s.stiffness), "damping_ratio": s.damping_ratio},
        "loop": {"cycles": s.cycles, "overruns": s.overruns, "period_us_p99": s.period_us_p99,
                 "dc_sync_error_ns": s.dc_sync_error_ns},
        "drive_inputs": {str(k): v for k, v in (s.drive_inputs or {}).items()},
        "tools": s.tools or {},
        "objects": s.objects or {},
        "drawing": None if s.drawing is None else {"id": s.drawing[0], "progress": s.drawing[1]},
    }


#: the page's cookie that carries the token after its first load
COOKIE = "plugwork_token"


def _given_token(headers, query, cookies) -> str | None:
    auth = headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip()
    return query.get("token") or cookies.get(COOKIE)


def _warm(app: FastAPI) -> None:
    """Answer one request in-process, to a path no route has: Starlette builds its middleware
    stack and FastAPI its routes at the first request, holding the interpreter for ~0.15 s.
    That must not fall on a client's first request while the robot's loop runs beside it (on
    a real bus, past the drives' 50 ms watchdog)."""
    async def receive() -> dict:
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message: dict) -> None:
        pass

    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "GET", "scheme": "http",
             "path": "/api/v1/warm-up", "raw_path": b"/api/v1/warm-up", "query_string": b"", "root_path": "",
             "headers": [(b"host", b"127.0.0.1")], "client": ("127.0.0.1", 0), "server": ("127.0.0.1", 80)}
    asyncio.run(app(scope, receive, send))


def create_app(host: RobotHost, token: str, allowed_hosts: tuple[str, ...] = ()) -> FastAPI:
    """The FastAPI app over a robot host: typed routes, the event stream and the web app.
    `allowed_hosts`: host names it answers to besides the loopback ones (the address served)."""
    app = FastAPI(title="plugwork", version=__version__,
                  description="A running modular robot: its model, its state, and what it may be asked to do.")
    app.add_middleware(Guard, allowed_hosts=allowed_hosts, script_hashes=inline_script_hashes(STATIC / "index.html"))

    def token_ok(given: str | None) -> bool:
        return bool(given) and secrets.compare_digest(given.encode(), token.encode())

    def authorised(request: Request) -> None:
        if not token_ok(_given_token(request.headers, request.query_params, request.cookies)):
            raise HTTPException(401, "missing or wrong token (Authorization: Bearer TOKEN, or ?token=TOKEN)")

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, e: RequestValidationError):
        # the offending input is left out: it may be NaN, which JSON cannot carry back
        detail = [{"loc": list(err["loc"]), "msg": err["msg"], "type": err["type"]} for err in e.errors()]
        return JSONResponse({"detail": detail}, status_code=422)

    @app.exception_handler(Refused)
    async def _refused(request: Request, e: Refused):
        body = {"detail": str(e)}
        if e.status == 409:
            body["mode"] = host.mode
        return JSONResponse(body, status_code=e.status)

    @app.exception_handler(PlugworkError)
    async def _mistake(request: Request, e: PlugworkError):
        # what the request asks does not hold (a pose out of reach, a module the rig does not
        # have, a file that does not parse): the message names where
        return JSONResponse({"detail": str(e)}, status_code=422)

    @app.get("/api/v1/health", response_model=Ok)
    async def health():
        return {"ok": True}

    api = APIRouter(prefix="/api/v1", dependencies=[Depends(authorised)])
    for router in (_robot_routes(host), _module_routes(host), _move_routes(host), _tool_routes(host), _teaching_routes(host),
                   _drawing_routes(host), _design_routes(host), _rig_routes(host)):
        api.include_router(router)

    app.include_router(api)

    @app.websocket("/api/v1/stream")
    async def stream(ws: WebSocket):
        if not token_ok(_given_token(ws.headers, ws.query_params, ws.cookies)):
            await ws.close(code=1008, reason="missing or wrong token")
            return
        origin = ws.headers.get("origin")
        if origin is not None and urlsplit(origin).netloc != ws.headers.get("host", ""):
            await ws.close(code=1008, reason=f"origin {origin} is not this server's")
            return
        try:
            rate = float(ws.query_params.get("hz", STREAM_HZ))
        except ValueError:
            rate = float("nan")
        if not 1.0 <= rate <= 200.0:  # refuses nan too
            await ws.close(code=1008, reason="hz: a number of messages per second within 1..200")
            return
        await ws.accept()
        seq = max((e["seq"] for e in list(host.events)), default=0)
        # paced by deadlines, so that the rate holds whatever the sending took; a client that
        # reads slowly gets the newest state when it reads again, never a queue of old ones
        period, clock = 1.0 / rate, asyncio.get_running_loop().time
        due = clock()
        try:
            while True:
                for e in host.events_since(seq):
                    seq = e["seq"]
                    await ws.send_text(json.dumps(e))
                await ws.send_text('{"type": "state", ' + state_text(host)[1:])
                due, now = due + period, clock()
                if due < now - CATCH_UP * period:  # far behind (a client that does not read): from now
                    due = now
                await asyncio.sleep(max(0.0, due - now))
        except (WebSocketDisconnect, RuntimeError):
            return

    @app.get("/", response_class=HTMLResponse)
    async def page(request: Request):
        given = request.query_params.get("token")
        if not token_ok(given) and not token_ok(request.cookies.get(COOKIE)):
            return HTMLResponse("<h1>plugwork</h1><p>Open the link with its token, as the server printed it: "
                                "<code>http://HOST:PORT/?token=…</code></p>", status_code=401)
        page = HTMLResponse((STATIC / "index.html").read_text())
        if token_ok(given):  # from now on the cookie carries it; the page takes it out of the address bar
            page.set_cookie(COOKIE, token, httponly=True, samesite="strict", path="/")
        return page

    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    _warm(app)
    return app



# the routes, one router per resource -----------------------------------------------------------
async def _do(fn, *args):
    """Run a host call off the event loop (it waits for the robot's loop thread)."""
    return await asyncio.get_running_loop().run_in_executor(None, fn, *args)


def _robot_routes(host: RobotHost) -> APIRouter:
    """The robot: its model, its state, its mode, its modules' mounts and friction."""
    r = APIRouter(tags=["robot"])

    # the two hot reads answer with ready JSON (their models document them; re-validating a
    # known-good answer per request would only take interpreter time from the loop)
    @r.get("/robot", response_model=RobotOut)
    async def robot():
        return JSONResponse(host.model.describe())

    @r.get("/robot/{kind}", response_class=PlainTextResponse)
    async def robot_file(kind: str):
        names = {"urdf": "robot.urdf", "srdf": "robot.srdf", "mjcf": "robot.mjcf.xml", "network": "network.json"}
        if kind not in names:
            raise HTTPException(404, f"no file {kind!r}; files: {', '.join(names)}")
        text = await _do(host.model.file, names[kind])
        return PlainTextResponse(text, media_type="application/xml" if kind != "network" else "application/json")

    @r.get("/state", response_model=StateOut)
    async def state():
        return Response(state_text(host), media_type="application/json")

    @r.post("/mode", response_model=ModeOut)
    async def mode(req: ModeRequest):
        return await _do(host.set_mode, req.mode)

    return r


def _module_routes(host: RobotHost) -> APIRouter:
    """The robot's units: their history and identified parameters, their mounts, identification."""
    r = APIRouter(tags=["modules"])

    @r.get("/modules/{serial}", response_model=UnitOut)
    async def unit(serial: int):
        return await _do(host.model.unit, serial)

    @r.put("/modules/{serial}/mount", response_model=MountOut)
    async def mount(serial: int, req: MountRequest):
        return await _do(host.model.set_mount, serial, req.omega_deg)

    @r.get("/modules/{serial}/friction", response_model=FrictionOut)
    async def friction(serial: int):
        return await _do(host.model.friction, serial)

    @r.post("/identification", response_model=IdentificationOut)
    async def identification(req: IdentificationRequest):
        return await _do(host.identification.run, req.duration_s, req.seed, req.payload)

    return r


def _move_routes(host: RobotHost) -> APIRouter:
    """Moves: gains, joint poses, Cartesian references."""
    r = APIRouter(tags=["moves"])

    @r.put("/controller/gains", response_model=GainsOut)
    async def gains(req: GainsRequest):
        return await _do(host.moves.set_gains, req.stiffness, req.damping_ratio)

    @r.post("/pose", response_model=MoveOut)
    async def pose(req: PoseRequest):
        return await _do(host.moves.move_joints, req.q, req.home, req.duration)

    @r.post("/reference", response_model=MoveOut)
    async def reference(req: ReferenceRequest):
        return await _do(host.moves.move_frame, req.frame, req.position, req.rpy, req.duration, req.axis)

    return r


def _tool_routes(host: RobotHost) -> APIRouter:
    """Tools: a chain's end effector opened, closed, or set to a width."""
    r = APIRouter(tags=["tools"])

    @r.post("/tool", response_model=ToolOut)
    async def tool(req: ToolRequest):
        return await _do(host.tools.act, req.frame, req.command)

    return r


def _teaching_routes(host: RobotHost) -> APIRouter:
    """Teaching: points recorded by hand, and the sheet they make."""
    r = APIRouter(tags=["teaching"])

    @r.post("/teach/record", response_model=PointOut)
    async def record(frame: Tip = None):
        return await _do(host.teaching.record, frame)

    @r.get("/teach", response_model=TeachOut)
    async def teach(frame: Tip = None):
        return {**await _do(host.teaching.taught, frame),
                "suggested": [{"name": n, "corner": c, "width": w, "height": h} for n, (c, w, h) in PAPER_SHEETS.items()]}

    @r.post("/teach/sheet", response_model=SheetOut)
    async def sheet(frame: Tip = None):
        return await _do(host.teaching.make_sheet, frame)

    @r.delete("/teach/last", response_model=PointOut)
    async def undo(frame: Tip = None):
        return await _do(host.teaching.undo_point, frame)

    @r.delete("/teach", response_model=Ok)
    async def clear(frame: Tip = None):
        await _do(host.teaching.clear_points, frame)
        return {"ok": True}

    return r


def _drawing_routes(host: RobotHost) -> APIRouter:
    """Drawings: planned and checked on the taught sheet, run, followed."""
    r = APIRouter(tags=["drawing"])

    @r.post("/drawing", response_model=DrawingOut)
    async def drawing(req: DrawingRequest):
        return await _do(host.drawings.plan, req.shape, req.svg, req.size_mm, req.frame)

    @r.post("/drawing/{job_id}/run", response_model=DrawingRunOut)
    async def run_drawing(job_id: str):
        return await _do(host.drawings.run, job_id)

    @r.get("/drawing/{job_id}", response_model=DrawingProgress)
    async def drawing_progress(job_id: str):
        return await _do(host.drawings.progress, job_id)

    return r


def _design_routes(host: RobotHost) -> APIRouter:
    """The design assistant: a task in, ranked assemblies out, one built on the rig."""
    r = APIRouter(tags=["design"])

    @r.get("/design/tasks", response_model=DesignTasksOut)
    async def design_tasks():
        return {"tasks": shipped_tasks()}

    @r.post("/design", response_model=DesignOut)
    async def design(req: DesignRequest):
        task = read_task(req.task, req.task_yaml)
        return await _do(host.designs.run, task, req.top, req.budget, req.method)

    @r.post("/design/{job_id}/build", response_model=DesignBuiltOut)
    async def design_build(job_id: str, req: DesignBuildRequest):
        return await _do(host.build_design, job_id, req.rank)

    return r


def _rig_routes(host: RobotHost) -> APIRouter:
    """The simulated rig: the catalog's modules and where they plug, changes by hand, a hand on a tip."""
    r = APIRouter(tags=["rig"])

    @r.get("/catalog", response_model=CatalogOut)
    async def catalog():
        mods = [{"name": d.name, "kind": d.kind, "type": d.identifier.type, "summary": d.summary,
                 "input": d.input.name if d.input else None} for d in host.catalog.by_code.values() if not d.is_base]
        return {"modules": sorted(mods, key=lambda m: m["name"]), "rig": host.rig.layout()}

    @r.post("/rig/hand", response_model=HandOut)  # before /rig/{kind}, which would take it otherwise
    async def hand(req: HandRequest):
        return await _do(host.rig.push, req.frame, req.force, req.target)

    @r.delete("/rig/hand", response_model=HandOut)
    async def let_go(frame: Tip = None):
        return await _do(host.rig.let_go, frame)

    @r.post("/rig/{kind}", response_model=Ok)
    async def rig(kind: str, req: RigModuleRequest):
        return await _do(host.rig.change, kind, req.label, req.module, req.parent, req.connector, req.omega_deg)

    return r
