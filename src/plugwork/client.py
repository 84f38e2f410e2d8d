"""A small typed client for a running ``plugwork serve``: script the robot from another process.

    from plugwork.client import Client
    robot = Client("http://127.0.0.1:8321", token)
    robot.mode("running")
    robot.reference("ee_A", [0.5, 0.0, 0.3])
    robot.wait(lambda s: s["mode"] == "running" and max(map(abs, s["v"])) < 1e-3)

Every method returns the server's JSON answer; a refused request raises `Refused` with the
HTTP status and the server's reason (409: not in this mode, 422: bad input, 404: no such thing).
"""

from __future__ import annotations

import json
import time
from typing import Any, Callable, Iterator, Sequence

import httpx


class Refused(Exception):
    """The service said no: the HTTP status and its reason, as the API gave them."""

    def __init__(self, status: int, detail: str, mode: str | None = None) -> None:
        super().__init__(f"{status}: {detail}")
        self.status, self.detail, self.mode = status, detail, mode


class Client:
    """The network API from another process: one method per route, JSON in and out, errors as Refused."""

    def __init__(self, url: str, token: str, *, timeout: float = 30.0) -> None:
        self.url = url.rstrip("/")
        self.token = token
        self.http = httpx.Client(base_url=self.url + "/api/v1", headers={"Authorization": f"Bearer {token}"},
                                 timeout=timeout)

    def close(self) -> None:
        """Close the HTTP connection pool."""
        self.http.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _do(self, method: str, path: str, body: dict | None = None, timeout: Any = httpx.USE_CLIENT_DEFAULT,
            frame: str | None = None) -> Any:
        r = self.http.request(method, path, json=body, timeout=timeout, params=None if frame is None else {"frame": frame})
        if r.status_code >= 400:
            try:
                data = r.json()
            except ValueError:
                data = {"detail": r.text}
            detail = data.get("detail")
            raise Refused(r.status_code, detail if isinstance(detail, str) else json.dumps(detail), data.get("mode"))
        return r.json() if r.headers.get("content-type", "").startswith("application/json") and path.split("/")[-1] not in ("urdf", "srdf", "mjcf") else r.text

    # the robot ----------------------------------------------------------------------------------
    def health(self) -> dict:
        """GET /api/v1/health: whether the service and its loop run."""
        return httpx.get(self.url + "/api/v1/health", timeout=10).json()

    def robot(self) -> dict:
        """The current robot: chains, joints, modules, slaves and bodies."""
        return self._do("GET", "/robot")

    def file(self, kind: str) -> str:
        """The current model's 'urdf', 'srdf', 'mjcf' or 'network' file."""
        return self._do("GET", f"/robot/{kind}")

    def state(self) -> dict:
        """The latest published state: mode, joints, tips, controller and loop figures."""
        return self._do("GET", "/state")

    def mode(self, mode: str) -> dict:
        """Ask for a mode (held, running, teaching, ...); the state machine may refuse it."""
        return self._do("POST", "/mode", {"mode": mode})

    def tool(self, command: str | float, frame: str | None = None) -> dict:
        """Open, close, or send a chain's tool to a width (m); the answer once its fingers have
        stopped: the width they stand at and whether they hold something."""
        return self._do("POST", "/tool", {"frame": frame, "command": command})

    def gains(self, stiffness: Sequence[float], damping_ratio: float) -> dict:
        """New Cartesian stiffness and damping ratio for every Cartesian task."""
        return self._do("PUT", "/controller/gains", {"stiffness": list(stiffness), "damping_ratio": damping_ratio})

    def pose(self, q: Sequence[float] | None = None, *, home: bool = False, duration: float | None = None) -> dict:
        """Move the joints to `q` (or home) in `duration` seconds (default: as fast as the limits allow)."""
        return self._do("POST", "/pose", {"q": None if q is None else list(q), "home": home, "duration": duration})

    def reference(self, frame: str, position: Sequence[float], rpy: Sequence[float] | None = None,
                  duration: float | None = None, *, axis: Sequence[float] | None = None) -> dict:
        """Move `frame` to `position` (and to `rpy`, or with its Z along `axis`, twist free)."""
        return self._do("POST", "/reference", {"frame": frame, "position": list(position),
                                                "rpy": None if rpy is None else list(rpy),
                                                "axis": None if axis is None else list(axis), "duration": duration})

    # the units ------------------------------------------------------------------------------------
    def unit(self, serial: int) -> dict:
        """A unit of the robot: its history and identified parameters in the module store."""
        return self._do("GET", f"/modules/{serial}")

    def identify(self, duration_s: float = 20.0, *, seed: int = 0, payload: bool = False) -> dict:
        """Excite the running robot, identify its units (or a payload), keep them by serial and
        remodel: the report, when it is done (its progress is on the stream)."""
        return self._do("POST", "/identification", {"duration_s": duration_s, "seed": seed, "payload": payload},
                        timeout=None)

    # teaching (each chain's tip on its own; `frame` None: the first chain's) -------------------------
    def record(self, frame: str | None = None) -> dict:
        """Teaching: record where the tip is now."""
        return self._do("POST", "/teach/record", frame=frame)

    def points(self, frame: str | None = None) -> dict:
        """The points recorded with the tip, and its sheet."""
        return self._do("GET", "/teach", frame=frame)

    def sheet(self, frame: str | None = None) -> dict:
        """Make the tip's sheet of the three points last recorded with it (origin, +x, +y)."""
        return self._do("POST", "/teach/sheet", frame=frame)

    def clear_points(self, frame: str | None = None) -> dict:
        """Forget the points recorded with the tip."""
        return self._do("DELETE", "/teach", frame=frame)

    def undo_point(self, frame: str | None = None) -> dict:
        """Forget the last point recorded with the tip."""
        return self._do("DELETE", "/teach/last", frame=frame)

    # drawing ----------------------------------------------------------------------------------------
    def drawing(self, shape: str | None = None, *, svg: str | None = None, size_mm: float | None = None,
                frame: str | None = None) -> dict:
        """Plan a drawing (a built-in shape or an SVG) on the sheet taught with `frame` (default:
        the first chain's tip) and check that the robot reaches it."""
        return self._do("POST", "/drawing", {"shape": shape, "svg": svg, "size_mm": size_mm, "frame": frame})

    def run_drawing(self, drawing_id: str) -> dict:
        """Draw a planned drawing."""
        return self._do("POST", f"/drawing/{drawing_id}/run")

    def drawing_progress(self, drawing_id: str) -> dict:
        """A drawing's progress and, once done, its errors."""
        return self._do("GET", f"/drawing/{drawing_id}")

    # the simulated rig ----------------------------------------------------------------------------
    def plug(self, label: str, module: str, parent: str, connector: str, omega_deg: float = 0.0) -> dict:
        """Simulated rig: plug a module onto a free connector."""
        return self._do("POST", "/rig/plug", {"label": label, "module": module, "parent": parent,
                                              "connector": connector, "omega_deg": omega_deg})

    def insert(self, label: str, module: str, parent: str, connector: str) -> dict:
        """Simulated rig: insert a module between a connector and what hangs there."""
        return self._do("POST", "/rig/insert", {"label": label, "module": module, "parent": parent, "connector": connector})

    def unplug(self, label: str) -> dict:
        """Simulated rig: take a module (and everything below it) off."""
        return self._do("POST", "/rig/unplug", {"label": label})

    def design(self, task: dict | str, *, top: int = 3, budget: int = 3000, method: str = "auto") -> dict:
        """Search the catalog for the assemblies that meet `task` (an object, or a task file's
        YAML text): the ranked proposals, when the search is done (its progress is on the stream)."""
        body = {"task_yaml": task} if isinstance(task, str) else {"task": task}
        return self._do("POST", "/design", {**body, "top": top, "budget": budget, "method": method}, timeout=None)

    def build_design(self, design_id: str, rank: int = 1) -> dict:
        """Simulated rig: become proposal `rank` of a search (the runtime rediscovers it)."""
        return self._do("POST", f"/design/{design_id}/build", {"rank": rank})

    def push(self, force: Sequence[float], frame: str | None = None) -> dict:
        """A hand pushing the tip with a constant force (N, base axes); (0, 0, 0) lets go."""
        return self._do("POST", "/rig/hand", {"frame": frame, "force": list(force)})

    def hand_to(self, target: Sequence[float], frame: str | None = None) -> dict:
        """A hand that guides the tip to `target` (m, base frame) as a person would; called
        again while it holds, the hand moves on (a drag). `let_go()` releases it."""
        return self._do("POST", "/rig/hand", {"frame": frame, "target": list(target)})

    def let_go(self, frame: str | None = None) -> dict:
        """The hand lets go of the tip; the robot stays where it was (gravity compensation)."""
        return self._do("DELETE", "/rig/hand", frame=frame)

    # waiting --------------------------------------------------------------------------------------------
    def wait(self, condition: Callable[[dict], bool], timeout: float = 30.0, poll: float = 0.02) -> dict:
        """Poll the state until `condition(state)` holds; raises TimeoutError with the last state."""
        end = time.monotonic() + timeout
        while True:
            s = self.state()
            if condition(s):
                return s
            if time.monotonic() > end:
                raise TimeoutError(f"condition not met within {timeout:g} s; last state: mode {s['mode']}, t = {s['time']:.3f} s")
            time.sleep(poll)

    def stream(self, hz: float = 50.0) -> Iterator[dict]:
        """The WebSocket stream: state messages and events as they come (a generator)."""
        from websockets.sync.client import connect

        ws_url = self.url.replace("http", "ws", 1) + f"/api/v1/stream?token={self.token}&hz={hz}"
        with connect(ws_url) as ws:
            for message in ws:
                yield json.loads(message)
