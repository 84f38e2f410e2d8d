// plugwork web app, the 3D view: the robot, the table and the paper's sheets, each chain's
// taught sheet, the drawing's preview and trace, and the teaching handle a person drags.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import URDFLoader from 'urdf-loader';
import { $, act, api, app, tip } from '/static/ui.js';

const TABLE_CLEARANCE = 0.01;  // m: the hand keeps the pen this far above the table (the server clamps too)
const HAND_PERIOD_MS = 50;  // the handle's position goes to the server at most this often while dragging

THREE.Object3D.DEFAULT_UP.set(0, 0, 1);
const view = $('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
view.appendChild(renderer.domElement);
export const scene = new THREE.Scene();
scene.background = new THREE.Color('#f7f8fa');
const camera = new THREE.PerspectiveCamera(45, 1, 0.01, 50);
camera.position.set(1.9, -1.5, 1.4);
const orbit = new OrbitControls(camera, renderer.domElement);
orbit.target.set(0.45, 0, 0.45);
scene.add(new THREE.HemisphereLight('#ffffff', '#8090a0', 2.2));
const sun = new THREE.DirectionalLight('#ffffff', 1.6);
sun.position.set(2, -2, 4);
scene.add(sun);

// the table: a grid of 10 cm squares with its scale written along x and y (metres, base frame)
const grid = new THREE.GridHelper(2.4, 24, '#b8c0cc', '#dde2ea');
grid.rotation.x = Math.PI / 2;
scene.add(grid);
function label(text, colour = '#556070', height = 0.05) {
  const c = document.createElement('canvas'), g = c.getContext('2d');
  c.width = 256; c.height = 64;
  g.font = '600 40px system-ui, sans-serif'; g.fillStyle = colour; g.textAlign = 'center'; g.textBaseline = 'middle';
  g.fillText(text, 128, 32);
  const s = new THREE.Sprite(new THREE.SpriteMaterial({ map: new THREE.CanvasTexture(c), depthTest: false, transparent: true }));
  s.scale.set(height * 4, height, 1);
  return s;
}
for (let k = -4; k <= 10; k += 2) {
  if (k === 0) continue;
  const sx = label(`${(k / 10).toFixed(1)} m`); sx.position.set(k / 10, -0.06, 0.002); scene.add(sx);
  if (Math.abs(k) <= 6) { const sy = label(`y ${(k / 10).toFixed(1)}`); sy.position.set(-0.12, k / 10, 0.002); scene.add(sy); }
}
scene.add(new THREE.AxesHelper(0.15));

// the paper's sheets: suggested places to teach (dashed outlines, named)
const suggested = new THREE.Group();
scene.add(suggested);
export function drawSuggested(list) {
  redraw();
  suggested.clear();
  for (const s of list) {
    const [x, y, z] = s.corner;
    const pts = [[x, y], [x + s.width, y], [x + s.width, y + s.height], [x, y + s.height]].map(([a, b]) => new THREE.Vector3(a, b, z));
    const line = new THREE.LineLoop(new THREE.BufferGeometry().setFromPoints(pts), new THREE.LineDashedMaterial({ color: '#8a6d00', dashSize: 0.012, gapSize: 0.008 }));
    line.computeLineDistances();
    suggested.add(line);
    const t = label(s.name + ' (paper)', '#8a6d00', 0.045);
    t.position.set(x + s.width / 2, y + s.height + 0.035, z);
    suggested.add(t);
  }
}

// the teaching handle: a ball at the pen (moves in a plane) and an arrow above it (moves up and down)
const handle = new THREE.Group();
// drawn over the robot (a hand on the pen is always in reach, even where the pen hides it)
const handMaterial = () => new THREE.MeshStandardMaterial({ color: '#ff8c1a', depthTest: false, transparent: true, opacity: 0.9 });
const ball = new THREE.Mesh(new THREE.SphereGeometry(0.022), handMaterial());
ball.name = 'ball';
const arrow = new THREE.Mesh(new THREE.ConeGeometry(0.016, 0.04, 16), handMaterial());
arrow.rotation.x = Math.PI / 2;
arrow.position.set(0, 0, 0.08);
arrow.name = 'arrow';
const stem = new THREE.Mesh(new THREE.CylinderGeometry(0.004, 0.004, 0.06), handMaterial());
stem.rotation.x = Math.PI / 2;
stem.position.set(0, 0, 0.045);
stem.name = 'arrow';
handle.add(ball, arrow, stem);
for (const part of handle.children) part.renderOrder = 10;
scene.add(handle);
const band = new THREE.Line(new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3()]),
  new THREE.LineBasicMaterial({ color: '#ff8c1a' }));  // from the pen to the handle while dragging
scene.add(band);
const overlay = new THREE.Group();
scene.add(overlay);
let robot3d = null;

const VIEWS = { '3d': [[1.9, -1.5, 1.4], [0.45, 0, 0.45]], top: [[0.5, -0.0001, 2.6], [0.5, 0, 0]], front: [[0.5, -2.6, 0.5], [0.5, 0, 0.5]] };
app.view = '3d';
export function setView(name) {
  const [eye, target] = VIEWS[name];
  camera.position.set(...eye);
  orbit.target.set(...target);
  orbit.update();
  app.view = name;
  redraw();
  for (const v of Object.keys(VIEWS)) $('view-' + v).classList.toggle('on', v === name);
  arrow.visible = stem.visible = name !== 'top';  // in the top view it would point at the eye: Shift moves up and down
  $('draghint').textContent = name === 'front' ? 'front view: the ball moves in the vertical plane'
    : name === 'top' ? 'top view: the ball moves in the table\'s plane; Shift + drag: up and down'
      : 'the ball moves in the table\'s plane; the arrow (or Shift + drag): up and down';
}
app.screenOf = (p) => {  // pixel position of a base-frame point (page coordinates)
  const v = new THREE.Vector3(...p).project(camera), r = renderer.domElement.getBoundingClientRect();
  return [r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height];
};
app.handle = () => handle.position.toArray();

function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  redraw();
}
new ResizeObserver(resize).observe(view);

// The view is drawn when something in it changed, at most every MIN_FRAME_MS: a software
// renderer (a browser without a GPU, a test's headless one) otherwise takes a whole core.
const MIN_FRAME_MS = 33;
let dirty = true, drawn = 0;
export const redraw = () => { dirty = true; };
orbit.addEventListener('change', redraw);
THREE.DefaultLoadingManager.onLoad = redraw;  // the robot's meshes, which load after its model
function render(now) {
  requestAnimationFrame(render);
  if (!dirty || now - drawn < MIN_FRAME_MS) return;
  dirty = false;
  drawn = now;
  renderer.render(scene, camera);
}
requestAnimationFrame(render);

// dragging: a ray from the eye through the mouse, on a plane through the handle
const ray = new THREE.Raycaster();
const drag = { kind: null, plane: new THREE.Plane(), offset: new THREE.Vector3(), pointer: null, sent: null, timer: null, inflight: false };
function rayAt(ev) {
  const r = renderer.domElement.getBoundingClientRect();
  ray.setFromCamera(new THREE.Vector2((ev.clientX - r.left) / r.width * 2 - 1, 1 - (ev.clientY - r.top) / r.height * 2), camera);
  return ray;
}
function dragPlane(kind) {
  const p = handle.position;
  if (kind === 'vertical') {  // a vertical plane through the handle, facing the eye
    const n = new THREE.Vector3().subVectors(camera.position, p).setZ(0);
    if (n.lengthSq() < 1e-9) n.set(0, -1, 0);
    return drag.plane.setFromNormalAndCoplanarPoint(n.normalize(), p);
  }
  const n = app.view === 'front' ? new THREE.Vector3(0, 1, 0) : new THREE.Vector3(0, 0, 1);
  return drag.plane.setFromNormalAndCoplanarPoint(n, p);
}
renderer.domElement.addEventListener('pointerdown', (ev) => {
  if (!handle.visible || ev.button !== 0) return;
  const hit = rayAt(ev).intersectObjects(handle.children.filter((c) => c.visible), false)[0];
  if (!hit) return;
  drag.kind = hit.object.name === 'arrow' || ev.shiftKey ? 'vertical' : 'plane';
  drag.y0 = ev.clientY;
  drag.z0 = handle.position.z;
  const at = new THREE.Vector3();
  if (!ray.ray.intersectPlane(dragPlane(drag.kind), at)) { drag.kind = null; return; }
  drag.offset.subVectors(handle.position, at);
  drag.pointer = ev.pointerId;
  renderer.domElement.setPointerCapture(ev.pointerId);
  orbit.enabled = false;
  setDragging(true);
  ev.preventDefault();
  ev.stopImmediatePropagation();
}, true);
renderer.domElement.addEventListener('pointermove', (ev) => {
  if (!drag.kind || ev.pointerId !== drag.pointer) return;
  if (drag.kind === 'vertical' && app.view === 'top') {  // looking down, up and down is the mouse's y: 1 mm a pixel
    handle.position.z = Math.max(drag.z0 + (drag.y0 - ev.clientY) * 0.001, TABLE_CLEARANCE);
    return;
  }
  const at = new THREE.Vector3();
  if (!rayAt(ev).ray.intersectPlane(drag.plane, at)) return;
  at.add(drag.offset);
  const p = handle.position.clone();
  if (drag.kind === 'vertical') p.z = at.z; else p.copy(at);
  p.z = Math.max(p.z, TABLE_CLEARANCE);  // never through the table
  handle.position.copy(p);
  redraw();
});
const endDrag = (ev) => {
  if (!drag.kind || ev.pointerId !== drag.pointer) return;
  drag.kind = null;
  orbit.enabled = true;
  setDragging(false);
};
renderer.domElement.addEventListener('pointerup', endDrag);
renderer.domElement.addEventListener('pointercancel', endDrag);

async function sendHand() {  // the newest handle position, one request at a time
  if (drag.inflight) return;
  const p = handle.position.toArray();
  if (drag.sent && drag.sent.every((x, i) => Math.abs(x - p[i]) < 1e-4)) return;
  drag.inflight = true;
  await act('hand', () => api('POST', '/rig/hand', { frame: drag.frame, target: p }));
  drag.inflight = false;
  drag.sent = p;
}

function setDragging(on) {
  app.dragging = on;
  clearInterval(drag.timer);
  band.visible = on;
  if (on) {
    drag.sent = null;
    drag.frame = tip();  // the chain the hand took hold of
    app.drags.push({ view: app.view, kind: drag.kind, from: handle.position.toArray(), vmax: 0, zmin: Infinity, limitMargin: Infinity });
    sendHand();
    drag.timer = setInterval(sendHand, HAND_PERIOD_MS);
  } else {
    // the hand's last target goes out, then it lets go: the arm stays where it is (gravity compensation)
    app.released = (async () => {
      while (drag.inflight) await new Promise((r) => setTimeout(r, 5));
      await act('hand', () => api('DELETE', `/rig/hand?frame=${encodeURIComponent(drag.frame)}`));
    })();
  }
}

export async function loadModel() {
  const urdf = await api('GET', '/robot/urdf');
  const loader = new URDFLoader();
  loader.parseVisual = true;
  loader.parseCollision = false;
  const model = loader.parse(urdf);
  if (robot3d) scene.remove(robot3d);
  robot3d = model;
  robot3d.name = 'robot';
  scene.add(robot3d);
  addFingers();
  redraw();
}

// A gripper's fingers (the URDF has none: they are the module's own), where its drive says.
const FINGER_MATERIAL = new THREE.MeshStandardMaterial({ color: '#3a3a40' });
let fingers = [];  // [tip, stroke, thickness, left, right]
function addFingers() {
  fingers = [];
  for (const c of app.robot ? app.robot.chains : []) {
    const f = c.tool_fingers, link = f && robot3d.links[c.tool_body];
    if (!link) continue;
    const frame = new THREE.Group();
    frame.position.set(...f.xyz);
    frame.rotation.set(...f.rpy, 'ZYX');  // URDF's roll, pitch, yaw: about the fixed X, Y, Z
    const [left, right] = [0, 1].map(() => new THREE.Mesh(new THREE.BoxGeometry(...f.size), FINGER_MATERIAL));
    frame.add(left, right);
    link.add(frame);
    fingers.push([c.tip, c.tool_stroke, f.size[1], left, right]);
  }
}

function showFingers(tools) {
  for (const [tip, stroke, thickness, left, right] of fingers) {
    const width = tools && tools[tip] ? tools[tip].width : stroke;
    left.position.y = width / 2 + thickness / 2;
    right.position.y = -(width / 2 + thickness / 2);
  }
}

function sheetPoint(sheet, u, v, lift = 0) {
  const p = new THREE.Vector3(...sheet.origin);
  p.addScaledVector(new THREE.Vector3(...sheet.x), u).addScaledVector(new THREE.Vector3(...sheet.y), v)
    .addScaledVector(new THREE.Vector3(...sheet.z), lift);
  return p;
}

const SHEET_PAPER = new THREE.MeshBasicMaterial({ color: '#fffbe6', side: THREE.DoubleSide, transparent: true, opacity: 0.85 });
const OTHER_PAPER = new THREE.MeshBasicMaterial({ color: '#eef1f6', side: THREE.DoubleSide, transparent: true, opacity: 0.6 });

function drawSheet(s, picked) {
  const corners = [[0, 0], [s.width, 0], [s.width, s.height], [0, s.height]].map(([u, v]) => sheetPoint(s, u, v));
  const geo = new THREE.BufferGeometry().setFromPoints([corners[0], corners[1], corners[2], corners[0], corners[2], corners[3]]);
  overlay.add(new THREE.Mesh(geo, picked ? SHEET_PAPER : OTHER_PAPER));
  overlay.add(new THREE.LineLoop(new THREE.BufferGeometry().setFromPoints(corners), new THREE.LineBasicMaterial({ color: picked ? '#8a6d00' : '#8f98a8' })));
}

// What was taught and drawn: every chain's sheet (the picked chain's in colour), the picked
// chain's recorded points, the drawing's preview and the tip's trace.
export function drawOverlay() {
  redraw();
  overlay.clear();
  for (const pt of app.teach ? app.teach.points : []) {
    const m = new THREE.Mesh(new THREE.SphereGeometry(0.007), new THREE.MeshBasicMaterial({ color: '#2a5db0' }));
    m.position.set(...pt.position);
    overlay.add(m);
  }
  for (const [frame, taught] of Object.entries(app.taught)) if (taught.sheet && frame !== tip()) drawSheet(taught.sheet, false);
  const s = app.sheet;
  if (!s) return;
  drawSheet(s, true);
  if (app.drawing) {
    for (const stroke of app.drawing.preview) {
      const pts = stroke.map(([u, v]) => sheetPoint(s, u, v, 0.001));
      overlay.add(new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts), new THREE.LineBasicMaterial({ color: '#2a5db0' })));
    }
  }
  if (app.trace.length > 1) {
    overlay.add(new THREE.Line(new THREE.BufferGeometry().setFromPoints(app.trace), new THREE.LineBasicMaterial({ color: '#d0302f' })));
  }
}

// The simulated table's objects (a box a gripper picks up), where the state says they are.
const objects = new Map();
const OBJECT_MATERIAL = new THREE.MeshStandardMaterial({ color: '#33994d' });
function showObjects(list) {
  for (const [name, o] of Object.entries(list || {})) {
    let m = objects.get(name);
    if (!m) {
      m = new THREE.Mesh(new THREE.BoxGeometry(...o.size), OBJECT_MATERIAL);
      m.name = name;
      objects.set(name, m);
      scene.add(m);
    }
    m.position.set(...o.position);
    const [w, x, y, z] = o.quaternion;
    m.quaternion.set(x, y, z, w);
  }
}

// A new state in the view: the joints, the handle at the picked tip (or the band to it while
// dragging, with what a person judges of the drag), the drawing's trace.
let shown = '';
export function showState(s) {
  const fits = app.robot && s.q.length === app.robot.joints.length;
  if (robot3d && fits) app.robot.joints.forEach((j, i) => robot3d.setJointValue(j.name, s.q[i]));
  const at = s.tips[tip()];
  handle.visible = s.mode === 'teaching' && !!app.rig && app.rig.modules.length > 0 && !!at;
  if (at && !app.dragging) handle.position.set(...at.position);
  if (at && app.dragging) {
    band.geometry.setFromPoints([new THREE.Vector3(...at.position), handle.position.clone()]);
    const d = app.drags[app.drags.length - 1];
    const speed = Math.max(...s.v.map(Math.abs));
    if (speed > d.vmax) { d.vmax = speed; d.vmaxAt = { t: s.time, tip: at.position, handle: handle.position.toArray(), q: s.q, v: s.v }; }
    if (at.position[2] < d.zmin) { d.zmin = at.position[2]; d.zminAt = { t: s.time, tip: at.position, handle: handle.position.toArray(), q: s.q }; }
    if (fits) d.limitMargin = Math.min(d.limitMargin, ...app.robot.joints.map((j, i) => Math.min(s.q[i] - j.lower, j.upper - s.q[i])));
  }
  showObjects(s.objects);
  showFingers(s.tools);
  const placed = Object.values(s.objects || {}).map((o) => o.position.map((x) => x.toFixed(4)).join()).join()
    + Object.values(s.tools || {}).map((t) => t.width.toFixed(4)).join();
  const now = `${s.q.map((x) => x.toFixed(5)).join()} ${handle.visible} ${handle.position.toArray().map((x) => x.toFixed(4)).join()} ${placed}`;
  if (now !== shown) { shown = now; redraw(); }
  const pen = app.drawing && s.tips[app.drawing.frame];
  if (s.mode === 'drawing' && pen) {
    const p = new THREE.Vector3(...pen.position);
    if (!app.trace.length || app.trace[app.trace.length - 1].distanceTo(p) > 0.0005) { app.trace.push(p); drawOverlay(); }
  }
}
