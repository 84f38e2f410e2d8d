"""The web app in a real browser (Debian's Chromium driven by Playwright): topology and model,
the paper's experiment by mouse drags only (teach, draw, insert a module, teach, draw), and the
design panel. Screenshots go to tests/screenshots/ (look at them)."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from plugwork.client import Client
from plugwork.drawing import PAPER_SHEETS
from plugwork.service.server import launch
from test_client import TOKEN, server  # noqa: F401  (server is a fixture)

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
SHOTS = Path(__file__).parent / "screenshots"

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="Debian's chromium is not installed")]


def open_app(pw, robot, ready: str):
    """Chromium on the app's page, once `ready` (a JS condition) holds; the page's errors
    collected, and the console's (where the page's content security policy reports what it
    refused)."""
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(f"{e} {e.stack}"))
    # (an API refusal the app shows, a 4xx, is logged by the browser too: not an error of the page)
    page.on("console", lambda m: errors.append(f"console: {m.text}")
            if m.type == "error" and "the server responded with a status of 4" not in m.text else None)
    page.goto(f"{robot.url}/?token={TOKEN}")
    until(page, ready, timeout=30_000)
    return browser, page, errors


def until(page, condition: str, timeout: float = 30_000) -> None:
    """Wait for a JS condition, passed as a function: Playwright evaluates a bare expression
    with eval, which the page's content security policy refuses (as it should)."""
    page.wait_for_function(f"() => ({condition})", timeout=timeout)


def wait_js(page, condition: str, timeout: float = 20_000) -> None:
    """Wait for a condition in the page; on a timeout say what the page showed."""
    from playwright.sync_api import TimeoutError

    try:
        until(page, condition, timeout=timeout)
    except TimeoutError:
        shown = page.evaluate("({verdict: document.getElementById('verdict').textContent, mode: window.plugwork.state?.mode,"
                              " log: [...document.querySelectorAll('#log li')].slice(0, 12).map(li => li.textContent)})")
        raise AssertionError(f"not within {timeout / 1000:.0f} s: {condition}; the page showed {shown}") from None


def wait_at_rest(robot, near, timeout: float = 30.0, tolerance: float = 0.003, frame: str = "ee_A") -> np.ndarray:
    """Wait as a person watching would: until the tip rests within `tolerance` of `near`."""
    end = time.monotonic() + timeout
    while True:
        s = robot.state()
        tip = np.array(s["tips"][frame]["position"])
        if np.linalg.norm(tip - near) < tolerance and max(abs(x) for x in s["v"]) < 0.01:
            return tip
        assert time.monotonic() < end, f"the pen did not come to rest at the handle {near}: at {tip}, v = {s['v']}"
        time.sleep(0.05)


def mouse_path(page, a, b, steps: int = 20) -> None:
    """The mouse from pixel `a` to pixel `b` in small steps, as a hand moves it (about a second)."""
    for k in range(1, steps + 1):
        page.mouse.move(a[0] + (b[0] - a[0]) * k / steps, a[1] + (b[1] - a[1]) * k / steps)
        page.wait_for_timeout(40)


def one_drag(page, robot, a, b, shift: bool = False, frame: str = "ee_A") -> dict:
    """Press at pixel `a`, move to pixel `b`, wait until the pen rests at the handle, let go;
    then the pen must stay where the handle was let go."""
    js = page.evaluate
    page.mouse.move(*a)
    if shift:
        page.keyboard.down("Shift")
    page.mouse.down()
    if shift:
        page.keyboard.up("Shift")
    mouse_path(page, a, b)
    held_at = np.array(js("window.plugwork.handle()"))
    wait_at_rest(robot, held_at, frame=frame)
    page.mouse.up()
    js("window.plugwork.released")  # the hand has let go (a promise: evaluate waits for it)
    page.wait_for_timeout(1000)
    rest = wait_at_rest(robot, held_at, timeout=5.0, tolerance=0.005, frame=frame)  # it stays where it was let go
    return {"handle": held_at, "rest": rest}


def drag_to(page, robot, target, *, shift_mm: float = 0.0, frame: str = "ee_A") -> dict:
    """A person bringing the pen to `target`: the height first (the arrow above the ball, or
    in the top view a Shift-drag of `shift_mm` pixels up, 1 mm a pixel), then the ball in
    the view's plane to where `target` is on the screen."""
    js = page.evaluate
    screen = lambda p: js(f"window.plugwork.screenOf({list(map(float, p))})")  # noqa: E731
    view = js("window.plugwork.view")
    h = np.array(js("window.plugwork.handle()"))
    if view == "top" and shift_mm:
        a = screen(h)
        one_drag(page, robot, a, (a[0], a[1] - shift_mm), shift=True, frame=frame)
    elif view != "top" and abs(target[2] - h[2]) > 0.002:
        one_drag(page, robot, screen(h + [0, 0, 0.08]),
                 screen([h[0], h[1], target[2] + 0.08]), frame=frame)
    h = np.array(js("window.plugwork.handle()"))
    plane = [target[0], target[1], h[2]] if view != "front" else [target[0], h[1], target[2]]
    return one_drag(page, robot, screen(h), screen(plane), frame=frame)


def check_drags(drags: list[dict]) -> None:
    """What a person judges while dragging: no flailing, no joint at its stop, never through the table."""
    for d in drags:
        assert d["vmax"] < 1.0, f"a joint moved at {d['vmax']:.2f} rad/s during a drag: {d}"
        assert d["limitMargin"] > 0.01, f"a joint came within {d['limitMargin']:.3f} rad of its limit during a drag"
        assert d["zmin"] > 0.0, f"the pen went {-d['zmin'] * 1e3:.1f} mm into the table during a drag: {d}"


def teach_by_dragging(page, robot, corners, shot: str, shift_mm: float = 0.0, frame: str = "ee_A") -> list:
    page.click("#btn-teach")
    until(page, "window.plugwork.state.mode === 'teaching'")
    before = len(page.evaluate("window.plugwork.teach.points"))
    handles = []
    for k, corner in enumerate(corners):
        r = drag_to(page, robot, corner, shift_mm=shift_mm if k == 0 else 0.0, frame=frame)
        assert np.linalg.norm(r["rest"] - r["handle"]) < 0.005, (r["rest"], r["handle"])
        handles.append(r["handle"])
        page.click("#btn-record")
        until(page, f"window.plugwork.teach.points.length === {before + k + 1}")
        if k == 1:
            page.screenshot(path=SHOTS / shot)
    check_drags(page.evaluate("window.plugwork.drags"))
    recorded = np.array([p["position"] for p in page.evaluate("window.plugwork.teach.points")[-3:]])
    assert np.linalg.norm(recorded - np.array(handles), axis=1).max() < 0.005, (recorded, handles)
    sheets = page.evaluate("window.plugwork.history.sheets.length")
    page.click("#btn-sheet")
    until(page, f"window.plugwork.history.sheets.length === {sheets + 1}")
    return handles


def preview_and_draw(page, shape: str, size_mm: int) -> float:
    page.click("#btn-run")
    until(page, "window.plugwork.state.mode === 'running'")
    page.select_option("#shape", shape)
    page.fill("#size", str(size_mm))
    page.click("#btn-preview")
    until(page, "window.plugwork.verdict !== null", timeout=20_000)
    assert page.evaluate("window.plugwork.verdict.reachable"), page.inner_text("#verdict")
    page.click("#btn-draw")
    until(page, "window.plugwork.state.mode === 'drawing'", timeout=30_000)
    until(page, "window.plugwork.state.mode === 'running'", timeout=90_000)
    until(page, "window.plugwork.lastProgress && window.plugwork.lastProgress.state === 'done'", timeout=30_000)
    assert page.evaluate("window.plugwork.lastProgress.actual.filter(p => p[0] !== null).length") > 100
    return page.evaluate("window.plugwork.lastProgress.max_xy_error_mm")


def test_the_papers_experiment_through_the_page_by_dragging(server):  # noqa: F811
    """The paper's experiment as a newcomer does it in the page, with real mouse drags only:
    build, run, teach three corners (3D view), sheet, draw, insert a module, teach three
    corners (top view), sheet, draw. Each drag is judged as a person would judge it."""
    from playwright.sync_api import sync_playwright

    robot, proc = server
    SHOTS.mkdir(exist_ok=True)
    with sync_playwright() as pw:
        browser, page, errors = open_app(pw, robot, "window.plugwork && window.plugwork.ready && window.plugwork.state")
        js = page.evaluate
        started = time.monotonic()
        # 1. build: the 4-DOF robot, χ with its 8 slaves named, φ its bodies, the 3D model its 4 joints
        assert page.locator("#chi g.node").count() == 8
        assert "pen_tool" in page.text_content("#chi") and "serial 1008" in page.inner_html("#chi")
        assert page.locator("#phi g.node").count() == len(robot.robot()["bodies"])
        assert all(k in page.inner_text("#legend") for k in ("base", "joint", "link", "end effector"))
        assert "4-DOF robot" in page.inner_text("#summary") and js("window.plugwork.step") == "2:run"
        page.wait_for_timeout(500)
        page.screenshot(path=SHOTS / "1_discovered.png")

        # a refused click says why at the control: Draw before any preview, Record before Teach
        page.click("#btn-draw", force=True)  # greyed out (aria-disabled), yet a person can click it
        assert "preview the drawing first" in page.inner_text(".why[data-for=btn-draw]")
        page.click("#btn-record", force=True)
        assert "press Teach first" in page.inner_text(".why[data-for=btn-record]")

        # 2-4. run, teach the paper's sheet 1 by dragging in the 3D view, make the sheet
        page.click("#btn-run")
        until(page, "window.plugwork.state.mode === 'running'")
        (x, y, z), w, h = PAPER_SHEETS["sheet 1"]
        corners1 = [[x, y, z], [x + w, y, z], [x, y + h, z]]
        teach_by_dragging(page, robot, corners1, "2_teaching_3d.png")
        # what a person reads off the page: the sliders follow the arm, the readout shows the tip
        page.wait_for_timeout(300)
        q = np.array(robot.state()["q"])
        sliders = np.array(js("[...document.querySelectorAll('#joints input')].map(i => +i.value)"))
        assert np.abs(sliders - q).max() < 0.02, (sliders, q)
        tip_mm = np.array(robot.state()["tips"]["ee_A"]["position"]) * 1e3
        shown = [float(w) for w in page.inner_text("#tipxyz").replace("mm", "").split()[1::2]]
        assert np.abs(np.array(shown) - tip_mm).max() < 1.0, (shown, tip_mm)
        # a refusal by the server, at its control: a Cartesian target out of reach
        page.click("#btn-run")
        until(page, "window.plugwork.state.mode === 'running'")
        page.fill("#gx", "3000")
        page.click("#btn-go")
        until(page, "document.querySelector('.why[data-for=btn-go]')?.textContent.includes('cannot move ee_A to (3000')")
        # 5. draw
        e1 = preview_and_draw(page, "square", 100)
        page.wait_for_timeout(500)
        page.screenshot(path=SHOTS / "3_drawn.png")

        # 6. add a module (the arm sent home first, so that the longer arm clears the table; the
        # move says at its button how it ended): every view follows, the verdict is checked
        # again, the taught points stay
        page.click("#btn-home")
        until(page, "/arrived|stopped short/.test(document.querySelector('.why[data-for=btn-home]')?.textContent)",
                               timeout=20_000)
        assert "mrad from the target" in page.inner_text(".why[data-for=btn-home]")
        page.select_option("#bmodule", "joint_elbow_m")
        page.select_option("#bconn", "fore_link.output")
        page.click("#btn-insert")
        until(page, "document.getElementById('summary').textContent.startsWith('5-DOF robot')", timeout=15_000)
        until(page, "document.querySelectorAll('#chi g.node').length === 9")
        wait_js(page, "window.plugwork.verdict && window.plugwork.verdict.version === window.plugwork.robot.model_version")
        assert "5-DOF robot" in page.inner_text("#verdict")
        # Draw waits for the new verdict and for the robot, held after the change, to run again
        why = page.get_attribute("#btn-draw", "title")
        assert ("press Run first" in why) if js("window.plugwork.verdict.reachable") else ("cannot draw it" in why), why
        assert page.locator("#points li").count() == 3 and "taught with the 4-DOF robot" in page.inner_text("#points")
        assert js("window.plugwork.trace.length") == 0
        assert page.locator("#log li", has_text="reconfigured: 4 → 5 DOF").count() == 1

        # 7-8. teach the paper's sheet 2 in the top view (the pen lowered by Shift-drag first), draw
        page.click("#view-top")
        (x, y, z), w, h = PAPER_SHEETS["sheet 2"]
        corners2 = [[x, y, z], [x + w, y, z], [x, y + h, z]]
        tip_z = js("window.plugwork.state.tips.ee_A.position[2]")
        teach_by_dragging(page, robot, corners2, "4_teaching_top.png", shift_mm=(z - tip_z) * 1e3)
        assert js("window.plugwork.verdict") is None and "preview" in page.inner_text("#verdict")  # the old verdict is gone
        e2 = preview_and_draw(page, "square", 100)
        page.click("#view-3d")
        page.wait_for_timeout(500)
        page.screenshot(path=SHOTS / "5_drawn_5dof.png")
        elapsed = time.monotonic() - started
        assert js("window.plugwork.step") == "done"
        print(f"\nthe experiment through the page by dragging: {elapsed:.0f} s wall time (target 150 s); "
              f"x-y error max {e1:.2f} mm (4-DOF), {e2:.2f} mm (5-DOF)")
        assert e1 < 5.0 and e2 < 5.0
        assert not errors, errors

        # the server goes away: the page says so rather than showing the last mode
        proc.terminate()
        until(page, "document.getElementById('link').textContent === 'offline'", timeout=20_000)
        assert page.inner_text("#mode") == "unknown"
        browser.close()


def served(*args: str):
    """`plugwork serve ARGS` and a client of it (a generator: stopped when closed)."""
    proc, url, _ = launch(TOKEN, *args)
    robot = Client(url, TOKEN)
    yield robot
    robot.close()
    proc.terminate()
    proc.communicate(timeout=20)


@pytest.fixture()
def two_arms():
    yield from served("--example", "two_arms", "--plant", "ideal")


def test_chain_b_of_two_arms_is_taught_and_draws_in_the_page(two_arms):
    """On the robot with two arms a person picks chain B in the page, teaches its sheet by
    dragging its tip and draws on it: arm B draws, arm A keeps still and keeps no sheet."""
    from playwright.sync_api import sync_playwright

    robot = two_arms
    SHOTS.mkdir(exist_ok=True)
    with sync_playwright() as pw:
        browser, page, errors = open_app(pw, robot, "window.plugwork && window.plugwork.ready && window.plugwork.state")
        js = page.evaluate
        assert page.is_visible("#chain") and page.locator("#chain option").count() == 2
        assert js("window.plugwork.chain") == "ee_A"
        page.select_option("#chain", "ee_B")
        until(page, "window.plugwork.chain === 'ee_B' && window.plugwork.teach.frame === 'ee_B'")
        assert "ee_B" in page.inner_text("#tipname") and "ee_B" in page.inner_text("#teachtitle")
        page.click("#btn-run")
        until(page, "window.plugwork.state.mode === 'running'")
        a_before = np.array(robot.state()["tips"]["ee_A"]["position"])
        c = np.array([0.45, -0.30, 0.10])  # in front of arm B (its shoulder at y = -0.22)
        teach_by_dragging(page, robot, [c, c + [0.12, 0, 0], c + [0, 0.12, 0]], "9_two_arms_teaching_b.png", frame="ee_B")
        taught = robot.points("ee_B")
        assert taught["sheet"]["width"] == pytest.approx(0.12, abs=0.01), taught["sheet"]
        assert robot.points("ee_A")["sheet"] is None and robot.points("ee_A")["points"] == []
        e = preview_and_draw(page, "square", 60)
        assert js("window.plugwork.drawing.frame") == "ee_B"
        until(page, "window.plugwork.history.drawings.length > 0")  # the drawing's end, as its event told the page
        assert js("window.plugwork.history.drawings.at(-1).frame") == "ee_B"
        a_after = np.array(robot.state()["tips"]["ee_A"]["position"])
        assert np.linalg.norm(a_after - a_before) < 0.005, (a_before, a_after)  # arm A kept still throughout
        page.wait_for_timeout(500)
        page.screenshot(path=SHOTS / "10_two_arms_drawn_b.png")
        print(f"\nchain B of two_arms, taught and drawn through the page: x-y error max {e:.2f} mm")
        assert e < 5.0
        # back to chain A: its own (empty) teaching, and no sheet to draw on
        page.select_option("#chain", "ee_A")
        until(page, "window.plugwork.teach.frame === 'ee_A' && window.plugwork.sheet === null")
        page.click("#btn-preview", force=True)  # greyed out, yet a person can click it
        assert "teach a sheet for ee_A first" in page.inner_text(".why[data-for=btn-preview]")
        assert not errors, errors
        browser.close()


def test_the_design_panel_proposes_builds_and_runs_an_assembly(server):  # noqa: F811
    """A task typed into the design panel, its proposals, one built on the rig (every view
    follows), and the new robot visiting the task's points."""
    import yaml
    from playwright.sync_api import sync_playwright

    from test_design import SEVERAL

    robot, _ = server
    SHOTS.mkdir(exist_ok=True)
    with sync_playwright() as pw:
        browser, page, errors = open_app(pw, robot, "window.plugwork && window.plugwork.ready && window.plugwork.designReady")
        page.click("#design summary")  # the panel opens
        assert "sheet1" in page.inner_text("#dtask") and "regions:" in page.input_value("#dyaml")
        page.fill("#dyaml", "points: [{xyz: [0.5, 0, 0.2]}]\ntool: hammer\n")
        page.click("#btn-design")
        until(page, "document.getElementById('dverdict').className === 'bad'", timeout=20_000)
        assert page.locator("#log li", has_text="no module named 'hammer'").count() == 1
        assert "no module named 'hammer'" in page.inner_text(".why[data-for=btn-design]")  # said at the button

        page.fill("#dyaml", yaml.safe_dump(SEVERAL))
        page.click("#btn-design")
        # a few seconds, but on a machine's first run the search's worker compiles the kernels
        # first (20 s alone, a minute beside the robot's loop and the browser)
        until(page, "document.getElementById('dverdict').className === 'ok'", timeout=240_000)
        assert page.locator("#dresults button").count() == 3
        assert page.evaluate("window.plugwork.design.proposals[0].modules") == 5
        page.locator("#design").scroll_into_view_if_needed()
        page.locator("#design").screenshot(path=SHOTS / "6_design_panel.png")

        page.locator("#dresults button").first.click()
        until(page, "document.getElementById('summary').textContent.startsWith('2-DOF robot')", timeout=20_000)
        until(page, "document.querySelectorAll('#chi g.node').length === 5")
        page.click("#btn-tour")
        until(page, "[...document.querySelectorAll('#log li')].some(li => li.textContent.startsWith('visited'))",
                               timeout=30_000)
        robot.wait(lambda s: max(abs(x) for x in s["v"]) < 0.005, timeout=15)
        last = page.evaluate("window.plugwork.design.targets.at(-1).position")
        tip = robot.state()["tips"]["ee_A"]["position"]
        assert np.linalg.norm(np.array(tip) - last) < 0.01, (tip, last)
        page.wait_for_timeout(500)
        page.screenshot(path=SHOTS / "7_design_built.png")
        assert not errors, errors
        browser.close()


def test_the_module_panel_shows_a_units_record_and_identifies_the_robot(catalog, tmp_path):
    """A unit identified in the store, the module panel opened: its history, and its identified
    law drawn (solid red, where the law puts it at the speeds a joint runs) over the catalog's
    (dashed), each term with its spread; a unit never identified shows the catalog's law and
    says so; Identify, clicked, excites the robot and keeps what it found on that unit."""
    from playwright.sync_api import sync_playwright

    from plugwork.bus.backends import read_assembly
    from plugwork.catalog.units import FrictionEstimate, UnitParameters, friction_torque
    from plugwork.examples import load_example
    from plugwork.model import build_robot
    from plugwork.store import ModuleStore

    reading = read_assembly(load_example("arm4_pen"), catalog)
    model = build_robot(reading.snapshot, catalog, mounts=reading.mounts)
    joint, other = model.joints[1], model.joints[2]
    code = next(m.description.identifier.product_code for m in model.modules.modules if m.serial == joint.serial)
    law = FrictionEstimate(viscous=0.8 * joint.viscous, coulomb=1.3 * joint.coulomb, viscous_std=0.01, coulomb_std=0.04,
                           terms=("viscous", "coulomb", "stribeck"), stribeck=0.5 * joint.coulomb, stribeck_std=0.05,
                           stribeck_velocity=0.06)
    store = tmp_path / "modules.sqlite"
    ModuleStore(store).identified("arm4", "full", [UnitParameters(serial=joint.serial, product_code=code, friction=law)], {})
    proc, url, _ = launch(TOKEN, "--store", str(store))  # the realistic plant: the catalog is not the world
    robot = Client(url, TOKEN)
    SHOTS.mkdir(exist_ok=True)
    try:
        with sync_playwright() as pw:
            browser, page, errors = open_app(pw, robot, "window.plugwork && window.plugwork.ready && window.plugwork.modulesReady")
            page.click("#modulepanel summary")
            page.select_option("#userial", str(joint.serial))
            until(page, f"window.plugwork.friction && window.plugwork.friction.serial === {joint.serial}")
            history = page.inner_text("#uhistory")
            assert f"serial {joint.serial}" in history and "1 identification(s)" in history and "on arm4 (full" in history
            legend = page.inner_text("#fplot .u-legend")
            assert "catalog (joint_" in legend and f"identified on unit {joint.serial}" in legend
            info = page.inner_text("#finfo")
            assert f"Coulomb {1.3 * joint.coulomb:.3f} ± 0.040 N m" in info and "Stribeck" in info
            assert f"Coulomb {joint.coulomb:.3f} N m" in info  # the catalog's line
            # the red curve passes where the law puts it, at a crawl and at speed
            for v in (0.05, 0.6 * joint.velocity, -0.6 * joint.velocity):
                tau = float(friction_torque(law.viscous, law.coulomb, np.array(v), law.stribeck, law.stribeck_velocity))
                rgb = page.evaluate("""([v, tau]) => {
                    const p = window.plugwork.frictionPlot, c = p.ctx, r = devicePixelRatio;
                    const x = Math.round((p.valToPos(v, 'x') + p.bbox.left / r) * r), y = Math.round((p.valToPos(tau, 'y') + p.bbox.top / r) * r);
                    let best = [0, 0, 0, 0];
                    for (let dy = -3; dy <= 3; dy++) { const d = c.getImageData(x, y + dy, 1, 1).data; if (d[0] - d[1] > best[0] - best[1]) best = d; }
                    return [...best];
                }""", [v, tau])
                assert rgb[0] > 150 and rgb[1] < 110 and rgb[2] < 110, (v, tau, rgb)
            page.locator("#modulepanel").scroll_into_view_if_needed()
            page.locator("#modulepanel").screenshot(path=SHOTS / "8_module_panel.png")
            page.select_option("#userial", str(other.serial))
            until(page, f"window.plugwork.friction.serial === {other.serial}")
            assert "not identified on this unit" in page.inner_text("#finfo") and "never identified" in page.inner_text("#uhistory")
            assert "identified on unit" not in page.inner_text("#fplot .u-legend")
            # the person identifies the robot from the panel: it excites, estimates, keeps, remodels
            page.click("#btn-identify", force=True)  # the robot is held: refused, and the button says why
            assert "press Run first" in page.inner_text(".why[data-for=btn-identify]")
            page.click("#btn-run")
            until(page, "window.plugwork.state.mode === 'running'")
            page.fill("#iduration", "8")
            page.click("#btn-identify")
            until(page, "window.plugwork.state.mode === 'identifying'", timeout=20_000)
            until(page, "document.getElementById('iverdict').className !== ''", timeout=90_000)
            assert page.get_attribute("#iverdict", "class") == "ok", page.inner_text("#iverdict")
            assert page.evaluate("window.plugwork.identified.outcome") in ("improved", "confirmed")
            until(page, f"window.plugwork.unit && window.plugwork.unit.serial === {other.serial} && "
                        "window.plugwork.unit.history.identifications.length === 1", timeout=20_000)
            until(page, "document.getElementById('fplot').innerText.includes('identified on unit')", timeout=30_000)
            assert robot.unit(other.serial)["identified"]["friction"] is not None  # kept in the store, by serial
            page.locator("#modulepanel").screenshot(path=SHOTS / "8b_module_panel_identified.png")
            # the token left the address bar (and so the history); the page works on from its cookie
            assert "token" not in page.url and page.url.rstrip("/") == url
            page.reload()
            until(page, "window.plugwork && window.plugwork.ready && window.plugwork.modulesReady")
            assert "token" not in page.url and page.evaluate("document.cookie") == ""  # HttpOnly: not for scripts
            assert not errors, errors  # the app runs under its content security policy: nothing refused
            browser.close()
    finally:
        robot.close()
        proc.terminate()
        proc.communicate(timeout=20)


@pytest.fixture()
def gripper_rig():
    yield from served("--example", "arm7_gripper", "--object", "0.5,0")


def test_the_gripper_picks_up_a_box_from_the_page(gripper_rig):
    """arm7_gripper with a 40 mm box on the table (`serve --object 0.5,0`): a person sends the
    gripper over the box and down with the Cartesian target, clicks Close (the page says it
    holds something), lifts it (the box comes up, in the state and the 3D view) and clicks
    Open (the box falls back on the table)."""
    from playwright.sync_api import sync_playwright

    robot = gripper_rig
    SHOTS.mkdir(exist_ok=True)
    box = lambda: np.array(robot.state()["objects"]["object1"]["position"])  # noqa: E731
    with sync_playwright() as pw:
        browser, page, errors = open_app(pw, robot, "window.plugwork && window.plugwork.ready && window.plugwork.state")
        assert page.is_visible("#toolpanel")
        until(page, "/gripper at 85.0 mm/.test(document.getElementById('tstate').textContent)")
        page.click("#btn-run")
        until(page, "window.plugwork.state.mode === 'running'")

        def go(z_mm: float) -> str:
            page.fill("#gx", "500")
            page.fill("#gy", "0")
            page.fill("#gz", str(z_mm))
            page.check("#gdown")
            page.click("#btn-go")
            said = ".why[data-for=btn-go]"
            until(page, f"/moving|refused/.test(document.querySelector('{said}')?.textContent)", timeout=30_000)
            assert "refused" not in page.inner_text(said), page.inner_text(said)
            until(page, f"/arrived|stopped short/.test(document.querySelector('{said}')?.textContent)", timeout=40_000)
            return page.inner_text(said)

        assert go(155).startswith("arrived")
        assert go(35).startswith("arrived")  # the TCP 15 mm above the box's centre
        start = box()
        assert np.linalg.norm(start - [0.5, 0, 0.02]) < 0.003, start  # the fingers went down around it
        page.click("#btn-close")
        until(page, "/holding something/.test(document.getElementById('tstate').textContent)", timeout=30_000)
        until(page, "/tool ee_A: close, holding something 3[5-9]\\.\\d mm wide/.test(document.getElementById('log').textContent)")
        assert go(185).startswith("arrived")
        lifted = box()
        assert lifted[2] > start[2] + 0.13, lifted  # it came up with the gripper
        page.wait_for_timeout(300)
        page.screenshot(path=SHOTS / "11_gripper_holding.png")
        page.click("#btn-open")
        until(page, "/gripper at 85.0 mm$/.test(document.getElementById('tstate').textContent)", timeout=30_000)
        page.wait_for_timeout(800)
        assert abs(box()[2] - 0.02) < 0.003  # back on the table
        assert not errors, errors
        browser.close()
