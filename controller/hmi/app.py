"""The HMI's web application (FastAPI): the page, its JSON API and its web socket.

Every ``/api`` route but ``/api/login`` needs a session (Starlette's SessionMiddleware: a
cookie signed with a key made at start, HttpOnly, SameSite=strict; a restart logs everyone
out); without one it answers 401, the web socket closes with code 4401 (4403 for a page
of another origin). Selecting the
recipe and plan is an engineer's action (403 for an operator). Every action is written to
the audit log with its user and outcome, refusals included.
"""
from __future__ import annotations

import asyncio
import secrets
from pathlib import Path
from urllib.parse import urlsplit

from fastapi import Depends, FastAPI, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel
from starlette.middleware.sessions import SessionMiddleware

from controller.hmi.audit import AuditLog
from controller.hmi.engineer import engineer_routes
from controller.hmi.images import stored_images, stored_overlay
from controller.hmi.station import Refused, Station
from controller.hmi.users import Users
from controller.store.reader import StoreReader

STATIC = Path(__file__).with_name("static")
SESSION_S = 8 * 3600
PUSH_PERIOD_S = 0.2


class Login(BaseModel):
    user: str
    password: str


class CommandBody(BaseModel):
    command: str
    parts: int | None = None


class SelectBody(BaseModel):
    recipe: str
    plan: str


def choices(config_dir: Path) -> dict:
    """The recipes (config/recipes/*.yaml) and plans (config/plans/*.yaml) to choose from."""
    def names(sub: str) -> list[str]:
        d = config_dir / sub
        return sorted(p.name for p in d.glob("*.yaml") if not p.name.startswith(".")) if d.is_dir() else []
    return {"recipes": names("recipes"), "plans": names("plans")}


def _chosen(config_dir: Path, sub: str, name: str) -> str:
    if name not in choices(config_dir)[sub]:
        raise HTTPException(422, {"message": f"{sub[:-1]} {name!r}: not one of {config_dir / sub}/*.yaml",
                                  "file": str(config_dir / sub / name), "field": sub[:-1],
                                  "reason": "no such file"})
    return str(config_dir / sub / name)


class _Ctx:
    """What the routes share: the station, the users, the audit log, the choices' folder."""

    def __init__(self, station: Station, users: Users, audit: AuditLog, config_dir: Path):
        self.station, self.users, self.audit, self.cfg = station, users, audit, config_dir
        self.parts = StoreReader(station.db, cell=station.cell_cfg.name)   # the store's own backend

    @staticmethod
    def user(request: Request) -> dict:
        u = request.session.get("user")
        if not u:
            raise HTTPException(401, "log in first")
        return u

    def log(self, u: dict, action: str, outcome: str, state: str | None = None, **detail) -> None:
        """One audit line; ``state``: the PackML state the action arrived in (default: now)."""
        self.audit.write(user=u["name"], role=u["role"], action=action, outcome=outcome,
                         state=state or str(self.station.machine.state), **detail)

    def refused(self, u: dict, action: str, e: Refused, state: str | None = None, **detail) -> JSONResponse:
        self.log(u, action, "refused", state, message=e.message, **detail)
        return JSONResponse({"message": e.message, **e.detail}, status_code=e.status)

    def state(self) -> dict:
        return {**self.station.snapshot(), "parts": self.parts.last_parts()}

    def chosen(self, sub: str, name: str) -> str:
        return _chosen(self.cfg, sub, name)

    def looks(self, row: int) -> list[dict]:
        looks = self.parts.measurements(row)
        if looks is None:
            raise HTTPException(404, f"no part row {row}")
        return looks

    def geometry_for(self, row: int):
        """The selection's geometry if part ``row`` was inspected with its plan, else None."""
        sel, part = self.station.selection, self.parts.part(row)
        if sel is None or part is None or part.get("plan_digest") != sel.plan.plan_digest:
            return None
        return self.station.geometry


def create_app(station: Station, users: Users, audit: AuditLog, config_dir: str | Path,
               *, secret: str | None = None, https: bool = False) -> FastAPI:
    """``https``: served over TLS, so the session cookie is ``Secure`` (never sent in clear)."""
    app = FastAPI(title="viper HMI", docs_url=None, redoc_url=None, openapi_url=None)
    app.add_middleware(SessionMiddleware, secret_key=secret or secrets.token_urlsafe(32),
                       session_cookie="viper_hmi", max_age=SESSION_S, same_site="strict", https_only=https)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    ctx = _Ctx(station, users, audit, Path(config_dir))
    app.state.parts_reader = ctx.parts
    _session_routes(app, ctx)
    _station_routes(app, ctx)
    _live_route(app, ctx)
    engineer_routes(app, ctx)
    return app


def _session_routes(app: FastAPI, ctx: _Ctx) -> None:
    user = ctx.user

    @app.get("/")
    def index():
        return FileResponse(STATIC / "index.html")

    @app.post("/api/login")
    def login(body: Login, request: Request):
        who = ctx.users.check(body.user, body.password)
        st = str(ctx.station.machine.state)
        if who is None:
            ctx.audit.write(user=body.user, role="", action="login", outcome="refused", state=st)
            raise HTTPException(401, "unknown user or wrong password")
        request.session.clear()
        request.session["user"] = {"name": who.name, "role": who.role}
        ctx.audit.write(user=who.name, role=who.role, action="login", outcome="ok", state=st)
        return {"name": who.name, "role": who.role}

    @app.post("/api/logout")
    def logout(request: Request, u: dict = Depends(user)):
        ctx.log(u, "logout", "ok")
        request.session.clear()
        return {"ok": True}

    @app.get("/api/me")
    def me(u: dict = Depends(user)):
        return u


def _station_routes(app: FastAPI, ctx: _Ctx) -> None:
    user, station = ctx.user, ctx.station

    @app.get("/api/state")
    def state(u: dict = Depends(user)):
        return {**ctx.state(), "user": u}

    @app.get("/api/choices")
    def get_choices(u: dict = Depends(user)):
        return choices(ctx.cfg)

    @app.get("/api/parts")
    def get_parts(limit: int = 20, u: dict = Depends(user)):
        return ctx.parts.last_parts(max(1, min(int(limit), 1000)))

    @app.get("/api/parts/{row}/measurements")
    def get_measurements(row: int, u: dict = Depends(user)):
        return ctx.looks(row)

    _image_routes(app, ctx)

    @app.post("/api/select")
    def select(body: SelectBody, u: dict = Depends(user)):
        detail = {"recipe": body.recipe, "plan": body.plan}
        if u["role"] != "engineer":
            return ctx.refused(u, "select", Refused(403, "selecting the recipe and plan is an engineer's action"),
                               **detail)
        try:
            fut = station.select(_chosen(ctx.cfg, "recipes", body.recipe), _chosen(ctx.cfg, "plans", body.plan),
                                 u["name"])
        except Refused as e:
            return ctx.refused(u, "select", e, **detail)
        except HTTPException as e:
            ctx.log(u, "select", "refused", message=str(e.detail), **detail)
            raise
        try:
            fut.result(timeout=120)
        except Exception as e:
            ctx.log(u, "select", "failed", message=str(e), **detail)
            return JSONResponse({"message": f"the cell could not be built for {body.recipe}: {e}",
                                 "file": body.recipe, "field": "", "reason": str(e)}, status_code=422)
        ctx.log(u, "select", "accepted", **detail)
        return station.snapshot()["selection"]

    @app.post("/api/command")
    def command(body: CommandBody, u: dict = Depends(user)):
        detail = {"command": body.command, **({"parts": body.parts} if body.parts is not None else {})}
        arrived = str(station.machine.state)
        try:
            outcome = station.command(body.command, u["name"], parts=body.parts)
        except Refused as e:
            return ctx.refused(u, "command", e, arrived, **detail)
        ctx.log(u, "command", outcome, arrived, **detail)
        return JSONResponse({"outcome": outcome, "state": str(station.machine.state)}, status_code=202)

    @app.post("/api/alarms/{alarm_id}/ack")
    def ack(alarm_id: int, u: dict = Depends(user)):
        a = station.live.ack(alarm_id, u["name"])
        if a is None:
            raise HTTPException(404, f"no alarm {alarm_id}")
        ctx.log(u, "ack", "ok", alarm=alarm_id, code=a.code, device=a.device)
        return {"id": a.id, "acked_by": a.acked_by}


def _drawn(draw, what: str) -> bytes | None:
    """A drawing, or HTTP 500 naming what could not be drawn and why (never a traceback)."""
    try:
        return draw()
    except Exception as e:         # a frame or record the overlay cannot draw: the run is not affected
        raise HTTPException(500, f"cannot draw the image of {what}: {type(e).__name__}: {e}") from None


def _image_routes(app: FastAPI, ctx: _Ctx) -> None:
    user = ctx.user

    @app.get("/api/images/live/{setting}.jpg")
    def live_image(setting: int, u: dict = Depends(user)):
        """The last image of a setting with its looks drawn (controller/hmi/images.py)."""
        data = _drawn(lambda: ctx.station.images.jpeg(setting), f"setting {setting}")
        if data is None:
            raise HTTPException(404, f"no image of setting {setting} yet")
        return Response(data, media_type="image/jpeg", headers={"Cache-Control": "no-store"})

    @app.get("/api/parts/{row}/images")
    def part_images(row: int, u: dict = Depends(user)):
        """The stored images of part ``row`` (what the store's image policy kept)."""
        return stored_images(ctx.looks(row))

    @app.get("/api/parts/{row}/images/{setting}/{attempt}.jpg")
    def part_image(row: int, setting: int, attempt: int, u: dict = Depends(user)):
        looks, geometry = ctx.looks(row), ctx.geometry_for(row)
        data = _drawn(lambda: stored_overlay(ctx.station.image_dir, looks, setting, attempt, geometry),
                      f"part row {row}, setting {setting} look {attempt}")
        if data is None:
            raise HTTPException(404, f"part row {row}: no stored image of setting {setting} look {attempt}")
        return Response(data, media_type="image/jpeg", headers={"Cache-Control": "no-store"})


def _live_route(app: FastAPI, ctx: _Ctx) -> None:
    @app.websocket("/ws")
    async def ws(websocket: WebSocket):
        """A snapshot whenever the station's live version moved (polled every PUSH_PERIOD_S)."""
        if not websocket.session.get("user"):
            await websocket.close(code=4401)
            return
        origin = websocket.headers.get("origin")
        if origin is not None and urlsplit(origin).netloc != websocket.headers.get("host"):
            await websocket.close(code=4403)    # another site's page: not ours to feed
            return
        await websocket.accept()
        seen = -1
        recv = asyncio.ensure_future(websocket.receive())      # notices a browser that went away
        try:
            while True:
                v = ctx.station.live.version
                if v != seen:
                    seen = v
                    await websocket.send_json(await asyncio.to_thread(ctx.state))
                done, _ = await asyncio.wait({recv}, timeout=PUSH_PERIOD_S)
                if recv in done:
                    if recv.result()["type"] == "websocket.disconnect":
                        return
                    recv = asyncio.ensure_future(websocket.receive())
        except (WebSocketDisconnect, RuntimeError):
            return                              # the browser went away: nothing else to do
        finally:
            recv.cancel()
