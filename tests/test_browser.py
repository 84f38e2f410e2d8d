"""The web app in a real browser (Debian's Chromium driven by Playwright): topology and model,
start, teach by dragging and recording, draw with a live plot, plug a module from the build
panel. Screenshots go to tests/screenshots/ (look at them)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from test_client import TOKEN, above, guide, server  # noqa: F401  (server is a fixture)

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
SHOTS = Path(__file__).parent / "screenshots"

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="Debian's chromium is not installed")]


def open_app(pw, robot, ready: str):
    """Chromium on the app's page, once `ready` (a JS condition) holds; the page's errors collected."""
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(f"{e} {e.stack}"))
    page.goto(f"{robot.url}/?token={TOKEN}")
    page.wait_for_function(ready, timeout=30_000)
    return browser, page, errors


def test_the_web_app_end_to_end(server):  # noqa: F811
    from playwright.sync_api import sync_playwright

    robot, _ = server
    SHOTS.mkdir(exist_ok=True)
    with sync_playwright() as pw:
        browser, page, errors = open_app(pw, robot, "window.plugwork && window.plugwork.ready && window.plugwork.state")
        js = page.evaluate

        # the 4-DOF robot: χ has its 8 slaves, φ its bodies, the 3D model its 4 joints
        assert page.locator("#chi g.node").count() == 8
        assert page.locator("#phi g.node").count() == len(robot.robot()["bodies"])
        assert "4-DOF robot" in page.inner_text("#summary")
        assert js("Object.values(window.plugwork.state.q).length") == 4
        page.wait_for_timeout(500)
        page.screenshot(path=SHOTS / "1_discovered.png")

        # start the controller, then teach: a real drag of the handle moves the robot by the hand force
        page.click("#btn-run")
        page.wait_for_function("window.plugwork.state.mode === 'running'")
        page.click("#btn-teach")
        page.wait_for_function("window.plugwork.state.mode === 'teaching'")
        before = np.array(js("window.plugwork.state.tips.ee_A.position"))
        x, y = js("window.plugwork.screenOf(window.plugwork.handle())")
        page.mouse.move(x, y)
        page.mouse.down()
        for k in range(1, 11):
            page.mouse.move(x - 4 * k, y + 5 * k)
            page.wait_for_timeout(30)
        page.wait_for_timeout(800)  # the hand pulls the tip towards the handle
        page.mouse.up()
        js("window.plugwork.released")  # the hand has let go (a promise: evaluate waits for it)
        moved = np.linalg.norm(np.array(js("window.plugwork.state.tips.ee_A.position")) - before)
        assert moved > 0.02, f"dragging the handle moved the tip by {moved * 1e3:.1f} mm only"
        # back home under the controller, then teach the sheet's corners
        page.click("#btn-run")
        page.wait_for_function("window.plugwork.state.mode === 'running'")
        page.click("#btn-home")
        page.wait_for_timeout(500)
        robot.wait(lambda s: max(abs(x) for x in s["v"]) < 0.005, timeout=15)
        page.click("#btn-teach")
        page.wait_for_function("window.plugwork.state.mode === 'teaching'")
        # the person guides the pen to each corner (here through the same hand force) and records
        page.click("#btn-clear")
        for corner in ([0.47, -0.05, 0.10], [0.57, -0.05, 0.10], [0.47, 0.05, 0.10]):
            guide(robot, corner)
            page.click("#btn-record")
            page.wait_for_timeout(200)
        page.wait_for_function("document.querySelectorAll('#points li').length === 3")
        page.click("#btn-sheet")
        page.wait_for_function("document.getElementById('sheetinfo').textContent.startsWith('sheet ')")
        ready = above(robot.points()["sheet"])
        guide(robot, ready)
        page.screenshot(path=SHOTS / "2_taught.png")

        # run, send the pen above the sheet pointing down, choose a drawing, see the verdict,
        # run it, watch the plot fill
        page.click("#btn-run")
        page.wait_for_function("window.plugwork.state.mode === 'running'")
        for key, value in zip(("#gx", "#gy", "#gz"), ready):
            page.fill(key, f"{value * 1e3:.1f}")
        page.check("#gdown")
        page.click("#btn-go")
        page.wait_for_timeout(500)
        robot.wait(lambda s: max(abs(x) for x in s["v"]) < 0.005, timeout=10)
        page.select_option("#shape", "square")
        page.fill("#size", "50")
        page.click("#btn-preview")
        page.wait_for_function("document.getElementById('verdict').textContent.startsWith('reachable')", timeout=20_000)
        page.click("#btn-draw")
        page.wait_for_function("window.plugwork.state.mode === 'drawing'", timeout=10_000)
        page.wait_for_timeout(3000)
        page.screenshot(path=SHOTS / "3_drawing.png")
        page.wait_for_function("window.plugwork.state.mode === 'running'", timeout=60_000)
        page.wait_for_function("window.plugwork.lastProgress && window.plugwork.lastProgress.state === 'done'", timeout=10_000)
        drawn = js("window.plugwork.lastProgress.actual.filter(p => p[0] !== null).length")
        assert drawn > 100
        assert "max" in page.inner_text("#errors")
        page.wait_for_timeout(500)
        page.screenshot(path=SHOTS / "4_drawn.png")

        # the build panel: insert a joint module before the wrist; every view follows, no reload
        page.select_option("#bmodule", "joint_elbow_m")
        page.select_option("#bconn", "fore_link.output")
        page.fill("#blabel", "extra")
        page.click("#btn-insert")
        page.wait_for_function("document.getElementById('summary').textContent.startsWith('5-DOF robot')", timeout=15_000)
        page.wait_for_function("document.querySelectorAll('#chi g.node').length === 9")
        assert js("window.plugwork.robot.dof") == 5 and js("window.plugwork.state.q.length") == 5
        assert page.locator("#log li", has_text="reconfigured").count() >= 1
        page.wait_for_timeout(800)
        page.screenshot(path=SHOTS / "5_plugged.png")
        assert not errors, errors
        browser.close()


def test_the_design_panel_proposes_builds_and_runs_an_assembly(server):  # noqa: F811
    """A task typed into the design panel, its proposals, one built on the rig (every view
    follows), and the new robot visiting the task's points."""
    import yaml
    from playwright.sync_api import sync_playwright

    from test_design import SMALL

    robot, _ = server
    SHOTS.mkdir(exist_ok=True)
    with sync_playwright() as pw:
        browser, page, errors = open_app(pw, robot, "window.plugwork && window.plugwork.ready && window.plugwork.designReady")
        assert "sheet1" in page.inner_text("#dtask") and "regions:" in page.input_value("#dyaml")
        page.fill("#dyaml", "points: [{xyz: [0.5, 0, 0.2]}]\ntool: hammer\n")
        page.click("#btn-design")
        page.wait_for_function("document.getElementById('dverdict').className === 'bad'", timeout=20_000)
        assert page.locator("#log li", has_text="no module named 'hammer'").count() == 1

        page.fill("#dyaml", yaml.safe_dump(SMALL))
        page.click("#btn-design")
        # a few seconds, but on a machine's first run the search's worker compiles the kernels
        # first (20 s alone, a minute beside the robot's loop and the browser)
        page.wait_for_function("document.getElementById('dverdict').className === 'ok'", timeout=240_000)
        assert page.locator("#dresults button").count() == 3
        assert page.evaluate("window.plugwork.design.proposals[0].modules") == 5
        page.locator("#design").scroll_into_view_if_needed()
        page.locator("#design").screenshot(path=SHOTS / "6_design_panel.png")

        page.locator("#dresults button").first.click()
        page.wait_for_function("document.getElementById('summary').textContent.startsWith('2-DOF robot')", timeout=20_000)
        page.wait_for_function("document.querySelectorAll('#chi g.node').length === 5")
        page.click("#btn-tour")
        page.wait_for_function("[...document.querySelectorAll('#log li')].some(li => li.textContent.startsWith('visited'))",
                               timeout=30_000)
        robot.wait(lambda s: max(abs(x) for x in s["v"]) < 0.005, timeout=15)
        last = page.evaluate("window.plugwork.design.targets.at(-1).position")
        tip = robot.state()["tips"]["ee_A"]["position"]
        assert np.linalg.norm(np.array(tip) - last) < 0.01, (tip, last)
        page.wait_for_timeout(500)
        page.screenshot(path=SHOTS / "7_design_built.png")
        assert not errors, errors
        browser.close()
