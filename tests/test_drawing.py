"""The drawing application: sheets, shapes, trajectories within limits, reachability, drawing."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from plugwork.control import PAPER_STACK
from plugwork.drawing import (DrawPlugin, Sheet, TeachPlugin, Unreachable, builtin, check_reach, fit, from_svg, guide,
                              plan_drawing)
from plugwork.errors import PlugworkError
from plugwork.examples import load_example
from plugwork.runtime import ControllerPlugin, Runtime
from plugwork.sim import ModelErrorSpec, PlantConfig
from plugwork.sim.rig import VirtualRig

DT = 0.001


def test_sheet_from_three_points():
    s = Sheet.from_points([0.5, 0.0, 0.1], [0.7, 0.02, 0.1], [0.49, 0.15, 0.12])
    np.testing.assert_allclose([s.x @ s.x, s.y @ s.y, s.z @ s.z, s.x @ s.y, s.x @ s.z], [1, 1, 1, 0, 0], atol=1e-12)
    uv = np.array([[0.01, 0.02], [0.1, 0.05]])
    np.testing.assert_allclose(s.to_sheet(s.to_base(uv)), uv, atol=1e-12)
    assert s.z[2] > 0.98  # normal points up, away from the paper
    with pytest.raises(PlugworkError, match="on one line"):
        Sheet.from_points([0, 0, 0], [1, 0, 0], [2, 0, 0])


def test_shapes_fit_inside_the_margins(tmp_path):
    sheet = Sheet.horizontal([0.4, -0.1, 0.1], 0.2, 0.15)
    for name in ("square", "circle", "star", "house", "star_in_circle"):
        pts = np.vstack(fit(builtin(name), sheet, margin=0.02))
        assert pts.min() >= 0.02 - 1e-12 and pts[:, 0].max() <= 0.18 + 1e-12 and pts[:, 1].max() <= 0.13 + 1e-12
    svg = tmp_path / "d.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">'
                   '<path d="M 10 10 L 90 10 A 40 40 0 0 1 90 90 C 60 95 30 95 10 90 Z"/>'
                   '<path d="M 40 40 L 60 60"/></svg>')
    strokes = from_svg(svg)
    assert len(strokes) == 2
    assert strokes[0][:, 1].max() == pytest.approx(-10) and strokes[0][:, 1].min() < -89  # y flipped
    with pytest.raises(PlugworkError, match="no built-in drawing 'dragon'"):
        builtin("dragon")
    (tmp_path / "empty.svg").write_text('<svg xmlns="http://www.w3.org/2000/svg"></svg>')
    with pytest.raises(PlugworkError, match="no drawable path"):
        from_svg(tmp_path / "empty.svg")


def test_timeline_respects_speed_acceleration_and_the_sheet(robots):
    sheet = Sheet.horizontal([0.45, -0.09, 0.10], 0.2, 0.18)
    dyn = robots["arm4_pen"].dynamics
    start = dyn.frame_pose(dyn.frame_id("ee_A"), robots["arm4_pen"].q_home)
    tl = plan_drawing(sheet, fit(builtin("house"), sheet), start, DT, draw_speed=0.08, travel_speed=0.2, accel=0.8)
    speed = np.linalg.norm(tl.velocity, axis=1)
    assert speed[tl.pen_down].max() <= 0.08 * 1.02 and speed.max() <= 0.2 * 1.02
    assert np.linalg.norm(tl.acceleration, axis=1).max() <= 0.8 * 1.05
    height = (tl.position - sheet.origin) @ sheet.z
    assert np.abs(height[tl.pen_down]).max() < 1e-9  # pen down: on the paper
    assert height[~tl.pen_down][-1] == pytest.approx(0.02)  # ends lifted
    np.testing.assert_allclose(tl.rotation[tl.pen_down][:, :, 2] @ sheet.z, -1.0, atol=1e-9)  # pen normal to it
    np.testing.assert_allclose(tl.position[0], start[:3, 3])


def _rig_and_runtime(catalog, error=ModelErrorSpec(mass=0.05, inertia=0.05, com=0.002, seed=7)):
    rig = VirtualRig(load_example("arm4_pen"), catalog, PlantConfig(model_error=error))
    control = ControllerPlugin(PAPER_STACK)
    teach, draw = TeachPlugin(control), DrawPlugin(control)
    rt = Runtime(rig, catalog, [teach, draw, control]).start()
    return rig, rt, teach, draw


#: (s, m): the points a page on a busy machine sent while the pen was dragged straight down
#: (tests/test_browser.py under two busy loops; each went when the last one was answered)
BUSY_PAGE_DRAG = [(0.0, 0.0), (0.91, -0.037), (1.73, -0.113), (2.165, -0.152), (2.769, -0.191), (3.255, -0.273),
                  (3.938, -0.314), (4.789, -0.357), (5.811, -0.4), (6.698, -0.489), (7.496, -0.535), (8.404, -0.629),
                  (9.296, -0.677), (9.897, -0.777), (10.711, -0.828), (11.352, -0.881)]


def test_a_hand_whose_points_come_in_steps_does_not_fling_the_wrist(catalog):
    """The pen taken straight down with the points as a busy page sent them, 4-10 cm apart
    every 0.4-1 s. A hand that stopped dead at each point flung the light wrist past 1 rad/s
    (1.04); one that speeds up and slows down as a hand does keeps every joint below
    0.9 rad/s, and the pen still comes to the last point."""
    rig = VirtualRig(load_example("arm4_pen"), catalog)
    control = ControllerPlugin(PAPER_STACK)
    teach = TeachPlugin(control)
    rt = Runtime(rig, catalog, [teach, control]).start()
    rt.run(1.0)
    teach.begin(rt)
    rt.run(0.5)
    top, start, fastest = teach.tip(rt), rt.time, 0.0
    for k, (t, dz) in enumerate(BUSY_PAGE_DRAG):
        rig.hand(top + [0, 0, dz])
        end = start + (BUSY_PAGE_DRAG[k + 1][0] if k + 1 < len(BUSY_PAGE_DRAG) else t + 3.0)
        while rt.time < end:
            rt.cycle()
            fastest = max(fastest, float(np.abs(rt.api.v).max()))
    assert fastest < 0.9, fastest
    assert np.linalg.norm(teach.tip(rt) - (top + [0, 0, BUSY_PAGE_DRAG[-1][1]])) < 0.005


def test_square_and_circle_on_a_taught_sheet(catalog):
    rig, rt, teach, draw = _rig_and_runtime(catalog)
    c = np.array([0.47, -0.06, 0.10])
    points = [c, c + [0.12, 0, 0], c + [0, 0.12, 0]]
    teach.begin(rt)
    assert teach.control.gravity_only
    for p in points:  # the hand goes there; the plugin is never told where
        guide(rt, rig.hand, teach, p)
        teach.record(rt)
    teach.end(rt)
    assert not teach.control.gravity_only
    np.testing.assert_allclose(teach.recorded, points, atol=0.004)
    sheet = teach.sheet()
    for shape in ("square", "circle"):
        dyn = rt.robot.dynamics
        start = dyn.frame_pose(dyn.frame_id("ee_A"), rt.api.q)
        tl = plan_drawing(sheet, fit(builtin(shape), sheet), start, rt.period)
        check_reach(rt.robot, "ee_A", tl, rt.api.q, sheet)
        draw.begin(rt, tl)
        while draw.active:
            rt.cycle()
        m = tl.pen_down & ~np.isnan(draw.actual[:, 0])
        err = np.linalg.norm(sheet.to_sheet(draw.actual[m]) - sheet.to_sheet(tl.position[m]), axis=1)
        # with 5 % mass/inertia error, 2 mm CoM error and uncompensated joint friction; the
        # drawing's integral term takes out what friction holds back (measured: RMS 0.35 and
        # 0.43 mm, max 1.6 mm; without the term RMS 1.9 and 1.7 mm, max 2.5 and 2.6 mm)
        rms = np.sqrt(np.mean(err**2))
        assert err.max() < 2.2e-3 and rms < 0.8e-3, (shape, err.max(), rms)


def test_unreachable_sheet_is_refused_before_any_motion(catalog):
    rig, rt, teach, draw = _rig_and_runtime(catalog)
    rt.run(0.2)
    q, t = rig.plant.state().q.copy(), rt.time
    far = Sheet.horizontal([0.80, -0.09, 0.10], 0.18, 0.18)
    dyn = rt.robot.dynamics
    tl = plan_drawing(far, fit(builtin("square"), far), dyn.frame_pose(dyn.frame_id("ee_A"), rt.api.q), rt.period)
    with pytest.raises(Unreachable, match=r"4-DOF robot cannot reach sheet point \(-?\d+, -?\d+\) mm"):
        check_reach(rt.robot, "ee_A", tl, rt.api.q, far)
    assert rt.time == t and not draw.active
    np.testing.assert_array_equal(rig.plant.state().q, q)


NESTED = """<svg xmlns="http://www.w3.org/2000/svg" width="300" height="300" viewBox="0 0 300 300">
  <g transform="translate(100,10)">
    <g transform="scale(2) rotate(90)">
      <path d="M 0 0 L 10 0 L 10 5"/>
      <path d="M 0 0 L 20 0" transform="translate(0,-30)"/>
    </g>
  </g>
  <rect x="5" y="5" width="10" height="20" transform="translate(200,200) rotate(-30)"/>
  <path d="M 150 150 L 170 150"/>
</svg>"""


def _corners(strokes):
    return sorted({(round(float(x), 6), round(float(-y), 6)) for s in strokes for x, y in s})  # back to SVG's y down


def test_svg_group_and_element_transforms_are_applied(tmp_path):
    """Nested group transforms and an element's own transform put a shape where SVG says
    (svg2paths dropped them: translated shapes landed on top of each other)."""
    path = tmp_path / "nested.svg"
    path.write_text(NESTED)
    points = _corners(from_svg(path))
    # translate(100,10) scale(2) rotate(90): (x, y) -> (100 - 2y, 10 + 2x)
    for p in [(100, 10), (100, 30), (90, 30), (160, 10), (160, 50), (150, 150), (170, 150)]:
        assert any(abs(p[0] - x) < 1e-6 and abs(p[1] - y) < 1e-6 for x, y in points), (p, points)
    c, s = np.cos(np.radians(-30)), np.sin(np.radians(-30))
    for x, y in [(5, 5), (15, 5), (15, 25), (5, 25)]:
        want = (200 + c * x - s * y, 200 + s * x + c * y)
        assert any(abs(want[0] - a) < 1e-6 and abs(want[1] - b) < 1e-6 for a, b in points), (want, points)


@pytest.mark.slow
@pytest.mark.skipif(not Path(shutil.which("chromium") or "/usr/bin/chromium").exists(), reason="Debian's chromium is not installed")
def test_svg_strokes_land_where_the_browser_draws_them(tmp_path):
    """Chromium's own geometry (each shape's points through its screen transform) against ours."""
    from playwright.sync_api import sync_playwright

    path = tmp_path / "nested.svg"
    path.write_text(NESTED)
    ours = _corners(from_svg(path))
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=shutil.which("chromium") or "/usr/bin/chromium", args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 300, "height": 300})
        page.set_content(f"<html><body style='margin:0'>{NESTED}</body></html>")
        theirs = page.evaluate("""() => {
            const out = [];
            for (const el of document.querySelectorAll('path, rect')) {
                const m = el.getCTM();
                const n = Math.round(el.getTotalLength());
                const pts = el.tagName === 'rect'
                    ? [[0, 0], [1, 0], [1, 1], [0, 1]].map(([u, v]) => [el.x.baseVal.value + u * el.width.baseVal.value,
                                                                      el.y.baseVal.value + v * el.height.baseVal.value])
                    : [0, n].map(l => { const p = el.getPointAtLength(l); return [p.x, p.y]; });
                for (const [x, y] of pts) out.push([m.a * x + m.c * y + m.e, m.b * x + m.d * y + m.f]);
            }
            return out;
        }""")
        browser.close()
    for x, y in theirs:  # every end point the browser draws is one of ours
        assert any(abs(x - a) < 1e-3 and abs(y - b) < 1e-3 for a, b in ours), ((x, y), ours)
