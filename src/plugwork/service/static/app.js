// plugwork web app: topology, 3D robot, controls, teaching by hand, drawing, build panel, events.
// Talks only to the service's /api/v1 and its WebSocket stream. The token came in the page's
// URL once; the server keeps it in an HttpOnly cookie, so it leaves the address bar now.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import URDFLoader from 'urdf-loader';

if (new URLSearchParams(location.search).has('token')) history.replaceState(null, '', location.pathname + location.hash);
const $ = (id) => document.getElementById(id);
const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c]));
const mm = (p) => `(${p.map((x) => (1000 * x).toFixed(1)).join(', ')}) mm`;
const COLOURS = { base: '#6c757d', joint: '#2a5db0', link: '#e0a100', hub: '#1f9a8a', end_effector: '#b02a6a' };
const TABLE_CLEARANCE = 0.01;  // m: the hand keeps the pen this far above the table (the server clamps too)
const HAND_PERIOD_MS = 50;  // the handle's position goes to the server at most this often while dragging

const app = {
  robot: null, state: null, teach: null, sheet: null, drawing: null, verdict: null, trace: [], dragging: false, rig: null,
  jointsEdited: false, history: { ran: false, drawings: [], reconfigured: [], sheets: [] }, drags: [],
};
window.plugwork = app;  // for the browser tests and the curious
export { app, api, act, esc, log, scene };

async function api(method, path, body) {
  const r = await fetch('/api/v1' + path, {
    method, headers: { 'Content-Type': 'application/json' }, credentials: 'same-origin',
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  const type = r.headers.get('content-type') || '';
  const data = type.includes('json') ? await r.json() : await r.text();
  if (!r.ok) {
    const d = data && data.detail;
    throw new Error(typeof d === 'string' ? d : Array.isArray(d) ? d.map((e) => `${e.loc.join('.')}: ${e.msg}`).join('; ') : r.statusText);
  }
  return data;
}

function log(text, kind = '') {
  if (!$('log')) return;
  const li = document.createElement('li');
  li.textContent = text;
  if (kind) li.className = kind;
  $('log').prepend(li);
  while ($('log').children.length > 200) $('log').lastChild.remove();
}

// A message next to a control: why it was refused, or how a move it started ended.
const whyOf = (id) => document.querySelector(`.why[data-for="${id}"]`);
function say(control, text, kind = 'bad') {
  if (!control) return;
  let why = whyOf(control.id);
  if (!why) {
    why = document.createElement('div');
    why.className = 'why';
    why.dataset.for = control.id;
    (control.closest('.row, .group') || control).insertAdjacentElement('afterend', why);
  }
  why.textContent = text;
  delete why.dataset.rule;
  why.className = 'why ' + kind;
  why.hidden = !text;
}

// Run a request for a control; a refusal is said at the control (and in the log).
async function act(what, fn, control = null) {
  try {
    const r = await fn();
    say(control, '');
    return r;
  } catch (e) {
    say(control, `${what} refused: ${e.message}`);
    log(`${what} refused: ${e.message}`, 'bad');
    return null;
  }
}

// ---------------------------------------------------------------- what each control needs
// A control the robot's state does not allow is greyed out; its tooltip says why and what to
// do first, and a click on it says the same next to it (no request is sent).
const teachFrame = () => (app.robot && app.robot.chains.length ? app.robot.chains[0].tip : 'ee_A');
const nPoints = () => (app.teach ? app.teach.points.length : 0);
function needsRunning() {
  const m = app.state && app.state.mode;
  if (m === 'running') return '';
  if (m === 'teaching') return 'the robot is teaching (a hand moves it): press Run first';
  if (m === 'drawing') return 'a drawing is under way: wait for it to end, or press Run to stop it';
  if (m === 'fault') return 'the robot is in fault: press Hold, then Run';
  if (m === 'offline') return 'the server is gone: wait until the page is live again';
  return `the robot is ${m || 'not connected'}: press Run first`;
}
const RULES = {
  'btn-hold': () => (app.state ? '' : 'not connected to the robot'),
  'btn-run': () => (!app.state ? 'not connected to the robot' : app.state.mode === 'fault' ? 'the robot is in fault: press Hold first' : ''),
  'btn-teach': () => {
    const m = app.state && app.state.mode;
    if (m === 'drawing') return 'a drawing is under way: wait for it to end, or press Run to stop it';
    if (m === 'fault') return 'the robot is in fault: press Hold first';
    return app.state ? '' : 'not connected to the robot';
  },
  'btn-home': needsRunning, 'btn-pose': needsRunning, 'btn-go': needsRunning,
  'btn-record': () => (app.state && app.state.mode === 'teaching' ? '' : 'press Teach first, then drag the orange ball to a corner of the sheet'),
  'btn-undo': () => (nPoints() ? '' : 'no point recorded yet'),
  'btn-clear': () => (nPoints() ? '' : 'no point recorded yet'),
  'btn-sheet': () => (nPoints() >= 3 ? '' : `a sheet needs three recorded points (origin, +x, +y): ${nPoints()} recorded`),
  'btn-preview': () => (app.sheet ? '' : 'teach a sheet first: record three points, then Make sheet'),
  'btn-draw': () => {
    if (!app.verdict) return 'preview the drawing first';
    if (!app.verdict.reachable) return `the robot cannot draw it: ${app.verdict.reason}`;
    return needsRunning();
  },
  'btn-plug': () => (app.rig && app.rig.modules.length ? '' : 'there is no simulated rig: this robot is on a real bus'),
  'btn-insert': () => (app.rig && app.rig.modules.length ? '' : 'there is no simulated rig: this robot is on a real bus'),
};

function applyRules() {
  for (const [id, rule] of Object.entries(RULES)) {
    const b = $(id), why = rule();
    const said = whyOf(id);
    if (said && said.dataset.rule && said.textContent !== why) said.hidden = true;  // what a click on it said no longer holds
    b.classList.toggle('blocked', !!why);
    b.setAttribute('aria-disabled', why ? 'true' : 'false');
    b.title = why;
  }
}

function control(id, what, fn) {
  const b = $(id);
  b.addEventListener('click', () => {
    const why = RULES[id] && RULES[id]();
    if (why) { say(b, why, 'bad'); whyOf(id).dataset.rule = '1'; return; }
    act(what, fn, b);
  });
}

// ---------------------------------------------------------------- 3D view
THREE.Object3D.DEFAULT_UP.set(0, 0, 1);
const view = $('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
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
function drawSuggested(list) {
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
function setView(name) {
  const [eye, target] = VIEWS[name];
  camera.position.set(...eye);
  orbit.target.set(...target);
  orbit.update();
  app.view = name;
  for (const v of Object.keys(VIEWS)) $('view-' + v).classList.toggle('on', v === name);
  arrow.visible = stem.visible = name !== 'top';  // in the top view it would point at the eye: Shift moves up and down
  $('draghint').textContent = name === 'front' ? 'front view: the ball moves in the vertical plane'
    : name === 'top' ? 'top view: the ball moves in the table\'s plane; Shift + drag: up and down'
      : 'the ball moves in the table\'s plane; the arrow (or Shift + drag): up and down';
}
app.setView = setView;
app.screenOf = (p) => {  // pixel position of a base-frame point (page coordinates)
  const v = new THREE.Vector3(...p).project(camera), r = renderer.domElement.getBoundingClientRect();
  return [r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height];
};
app.handle = () => handle.position.toArray();
app.arrowTip = () => handle.position.clone().add(new THREE.Vector3(0, 0, 0.08)).toArray();

function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}
new ResizeObserver(resize).observe(view);

function render() {
  requestAnimationFrame(render);
  orbit.update();
  renderer.render(scene, camera);
}
render();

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
  await act('hand', () => api('POST', '/rig/hand', { frame: teachFrame(), target: p }));
  drag.inflight = false;
  drag.sent = p;
}

function setDragging(on) {
  app.dragging = on;
  clearInterval(drag.timer);
  band.visible = on;
  if (on) {
    drag.sent = null;
    app.drags.push({ view: app.view, kind: drag.kind, from: handle.position.toArray(), vmax: 0, zmin: Infinity, limitMargin: Infinity });
    sendHand();
    drag.timer = setInterval(sendHand, HAND_PERIOD_MS);
  } else {
    // the hand's last target, then it lets go: the arm stays where it is (gravity compensation)
    const last = handle.position.toArray();
    app.releasedAt = last;
    app.released = (async () => {
      while (drag.inflight) await new Promise((r) => setTimeout(r, 5));
      await act('hand', () => api('DELETE', `/rig/hand?frame=${encodeURIComponent(teachFrame())}`));
    })();
  }
}

async function loadModel() {
  const urdf = await api('GET', '/robot/urdf');
  const loader = new URDFLoader();
  loader.parseVisual = true;
  loader.parseCollision = false;
  const model = loader.parse(urdf);
  if (robot3d) scene.remove(robot3d);
  robot3d = model;
  robot3d.name = 'robot';
  scene.add(robot3d);
}

function sheetPoint(sheet, u, v, lift = 0) {
  const p = new THREE.Vector3(...sheet.origin);
  p.addScaledVector(new THREE.Vector3(...sheet.x), u).addScaledVector(new THREE.Vector3(...sheet.y), v)
    .addScaledVector(new THREE.Vector3(...sheet.z), lift);
  return p;
}

function drawOverlay() {
  overlay.clear();
  for (const pt of app.teach ? app.teach.points : []) {
    const m = new THREE.Mesh(new THREE.SphereGeometry(0.007), new THREE.MeshBasicMaterial({ color: '#2a5db0' }));
    m.position.set(...pt.position);
    overlay.add(m);
  }
  const s = app.sheet;
  if (!s) return;
  const corners = [[0, 0], [s.width, 0], [s.width, s.height], [0, s.height]].map(([u, v]) => sheetPoint(s, u, v));
  const geo = new THREE.BufferGeometry().setFromPoints([corners[0], corners[1], corners[2], corners[0], corners[2], corners[3]]);
  overlay.add(new THREE.Mesh(geo, new THREE.MeshBasicMaterial({ color: '#fffbe6', side: THREE.DoubleSide, transparent: true, opacity: 0.85 })));
  overlay.add(new THREE.LineLoop(new THREE.BufferGeometry().setFromPoints(corners), new THREE.LineBasicMaterial({ color: '#8a6d00' })));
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

// ---------------------------------------------------------------- topology (χ and φ)
function layoutTree(nodes, parentOf) {
  // depth-first: y by depth, x by leaf order; returns {id: [x, y]}
  const kids = {};
  for (const n of nodes) { const p = parentOf(n); (kids[p] ||= []).push(n); }
  const pos = {};
  let leaf = 0;
  const walk = (n, depth) => {
    const ch = kids[n.id] || [];
    if (!ch.length) { pos[n.id] = [leaf++, depth]; return; }
    ch.forEach((c) => walk(c, depth + 1));
    const xs = ch.map((c) => pos[c.id][0]);
    pos[n.id] = [(Math.min(...xs) + Math.max(...xs)) / 2, depth];
  };
  (kids[null] || []).forEach((r) => walk(r, 0));
  return { pos, width: Math.max(leaf, 1), depth: Math.max(...Object.values(pos).map((p) => p[1]), 0) + 1 };
}

// nodes: {id, lines: [bold, small], colour, tip, edge}
function drawTree(svg, nodes, parentOf) {
  const { pos, width, depth } = layoutTree(nodes, parentOf);
  const W = svg.clientWidth || 310, dy = Math.max(34, Math.min(46, 620 / depth)), dx = W / (width + 0.5);
  const bw = Math.min(96, dx * 0.95);
  svg.setAttribute('viewBox', `0 0 ${W} ${depth * dy + 22}`);
  svg.style.height = `${depth * dy + 22}px`;
  const xy = (id) => [(pos[id][0] + 0.75) * dx, pos[id][1] * dy + 16];
  let out = '';
  for (const n of nodes) {
    const p = parentOf(n);
    if (p === null || !(p in pos)) continue;
    const [x1, y1] = xy(p), [x2, y2] = xy(n.id);
    out += `<line x1="${x1}" y1="${y1}" x2="${x2}" y2="${y2}" stroke="#9aa3b5"/>`;
    if (n.edge) out += `<text class="edge" x="${(x1 + x2) / 2 + 3}" y="${(y1 + y2) / 2 + 3}" fill="#445">${esc(n.edge)}</text>`;
  }
  for (const n of nodes) {
    const [x, y] = xy(n.id);
    out += `<g class="node" data-id="${esc(n.id)}"><title>${esc(n.tip)}</title>`
      + `<rect x="${x - bw / 2}" y="${y - 12}" width="${bw}" height="24" rx="4" fill="${n.colour}"/>`
      + `<text x="${x}" y="${y - 1.5}" fill="#fff" text-anchor="middle" font-weight="600">${esc(n.lines[0])}</text>`
      + `<text x="${x}" y="${y + 8.5}" fill="#eef" text-anchor="middle" class="small">${esc(n.lines[1])}</text></g>`;
  }
  svg.innerHTML = out;
}

function drawTopology() {
  const r = app.robot;
  const moduleOfPos = {}, typeOfModule = {};
  for (const m of r.modules) { m.positions.forEach((p) => { moduleOfPos[p] = m; }); typeOfModule[m.label] = m.type; }
  const chi = r.network.map((s) => {
    const m = moduleOfPos[s.position];
    const ports = s.open_ports.join(', ');
    return {
      id: s.position, colour: COLOURS[m && m.type] || '#444',
      lines: [m ? m.module : s.module, `#${s.position} · s${s.serial}`],
      edge: s.parent_port === null ? '' : `port ${s.parent_port}`,
      tip: `slave #${s.position}: module ${m ? `${m.module} (${m.type}), named ${m.label}` : s.module}, serial ${s.serial}, `
        + `product code 0x${s.product_code.toString(16).padStart(8, '0')}; open ports ${ports}; `
        + (s.parent === 0 ? 'first on the ring (after the master)' : `on slave #${s.parent}, port ${s.parent_port}`),
      parent: s.parent === 0 ? null : s.parent,
    };
  });
  drawTree($('chi'), chi, (n) => n.parent);
  const parentBody = {}, edgeOf = {};
  for (const e of r.edges) { parentBody[e.child] = e.parent; edgeOf[e.child] = e; }
  const phi = r.bodies.map((b) => {
    const e = edgeOf[b.name];
    return {
      id: b.name, colour: COLOURS[typeOfModule[b.module]] || '#444',
      lines: [b.name.replace('_proximal', ' ·p').replace('_distal', ' ·d'), `${b.mass.toFixed(2)} kg`],
      edge: e && e.kind !== 'fixed' ? `⟳ ${e.name}` : '',
      tip: `body ${b.name} of module ${b.module}, ${b.mass.toFixed(3)} kg` + (e ? `; ${e.kind} joint ${e.name} from ${e.parent}` : ''),
    };
  });
  drawTree($('phi'), phi, (b) => parentBody[b.id] ?? null);
  const legend = $('legend');  // colours set on the elements: the page's policy allows no inline style attribute
  legend.replaceChildren(...Object.entries(COLOURS).map(([k, c]) => {
    const span = document.createElement('span'), swatch = document.createElement('i');
    swatch.style.background = c;
    span.append(swatch, k.replace('_', ' '));
    return span;
  }));
  const note = document.createElement('span');
  note.className = 'small';
  note.textContent = 'a node: module name, ring position #, serial s; hover for more';
  legend.append(note);
}

// ---------------------------------------------------------------- panels
function fillJoints() {
  const r = app.robot;
  const s = app.state && app.state.q.length === r.joints.length ? app.state : null;
  $('joints').innerHTML = r.joints.map((j, i) => `<label>${esc(j.name)}<input type="range" min="${j.lower}" max="${j.upper}" step="0.01"
     value="${s ? s.q[i] : r.home[i]}" data-i="${i}"><span>${(s ? s.q[i] : r.home[i]).toFixed(3)}</span></label>`).join('');
  for (const input of $('joints').querySelectorAll('input')) {
    input.oninput = () => { app.jointsEdited = true; input.nextSibling.textContent = (+input.value).toFixed(3); };
  }
  app.jointsEdited = false;
}

function followJoints(q) {  // the sliders show the arm, unless the person is setting a pose
  if (app.jointsEdited) return;
  const inputs = $('joints').querySelectorAll('input');
  if (inputs.length !== q.length) return;
  inputs.forEach((input, i) => {
    if (document.activeElement === input) return;
    input.value = q[i];
    input.nextSibling.textContent = q[i].toFixed(3);
  });
}

function fillGains(k, z) {
  const names = ['x N/m', 'y N/m', 'z N/m', 'roll', 'pitch', 'yaw'];
  $('gains').innerHTML = names.map((n, i) => `<label>${n}<input type="number" data-i="${i}" value="${k[i]}" step="10" min="0"></label>`).join('');
  $('zeta').value = z;
}

async function loadRobot() {
  app.robot = await api('GET', '/robot');
  const chains = app.robot.chains.map((c) => `${c.name}: ${c.joints.length} joints${c.tool ? ', ' + c.tool : ''}`).join('; ');
  $('summary').textContent = `${app.robot.dof}-DOF robot, model v${app.robot.model_version}, ${app.robot.modules.length} modules (${chains})`;
  drawTopology();
  $('mserial').innerHTML = app.robot.modules.filter((m) => m.parent).map((m) =>
    `<option value="${m.serial}">${esc(m.label)} (${esc(m.module)}, serial ${m.serial}, Ω ${m.omega_deg.toFixed(0)}°)</option>`).join('');
  $('gframe').innerHTML = app.robot.chains.map((c) => `<option>${esc(c.tip)}</option>`).join('');
  fillJoints();
  if (app.onRobot) app.onRobot(app.robot);
  await loadBuild();
}

async function loadBuild() {
  const cat = await api('GET', '/catalog');
  app.rig = cat.rig;
  $('build').style.display = cat.rig.modules.length ? '' : 'none';
  $('bmodule').innerHTML = cat.modules.map((m) => `<option value="${esc(m.name)}">${esc(m.name)} (${esc(m.kind)})</option>`).join('');
  $('bconn').innerHTML = cat.rig.free_connectors.map((c) => `<option value="${esc(c.parent)}.${esc(c.connector)}">${esc(c.parent)}.${esc(c.connector)}</option>`).join('')
    + cat.rig.modules.filter((m) => m.parent).map((m) => `<option value="${esc(m.parent)}.${esc(m.connector)}">${esc(m.parent)}.${esc(m.connector)} (before ${esc(m.label)})</option>`).join('');
  $('modules').innerHTML = cat.rig.modules.map((m) => `<li>${esc(m.label)} <small>${esc(m.module)}${m.parent ? ' on ' + esc(m.parent) + '.' + esc(m.connector) : ''}</small>`
    + (m.parent ? `<button id="unplug-${esc(m.label)}" data-label="${esc(m.label)}">unplug</button>` : '') + '</li>').join('');
  for (const b of $('modules').querySelectorAll('button')) b.onclick = () => act('unplug', () => api('POST', '/rig/unplug', { label: b.dataset.label }), b);
}

async function loadTeach() {
  const t = await api('GET', '/teach');
  app.teach = t;
  const version = app.robot ? app.robot.model_version : null;
  $('points').innerHTML = t.points.map((p) => `<li>${mm(p.position)} <small>${p.model_version === version ? '' : `taught with the ${p.dof}-DOF robot (v${p.model_version})`}</small></li>`).join('');
  const changed = JSON.stringify(t.sheet) !== JSON.stringify(app.sheet);
  app.sheet = t.sheet;
  drawSuggested(t.suggested);
  $('sheetinfo').textContent = t.sheet ? `sheet ${(1000 * t.sheet.width).toFixed(0)} × ${(1000 * t.sheet.height).toFixed(0)} mm at ${mm(t.sheet.origin)}`
    + (t.sheet.taught_with ? `, taught with the ${t.sheet.taught_with.dof}-DOF robot (v${t.sheet.taught_with.model_version})` : '') : 'no sheet yet';
  if (changed) forgetDrawing('a new sheet: preview the drawing on it');
  drawOverlay();
  applyRules();
}

function readout(s) {
  const tip = s.tips[teachFrame()];
  if (!tip) return;
  $('tipxyz').textContent = `x ${(1000 * tip.position[0]).toFixed(1)}  y ${(1000 * tip.position[1]).toFixed(1)}  z ${(1000 * tip.position[2]).toFixed(1)} mm`;
  const zAxis = tip.rotation.map((row) => row[2]);
  const tilt = Math.acos(Math.max(-1, Math.min(1, -zAxis[2]))) * 180 / Math.PI;
  $('tiptilt').textContent = `pen axis ${tilt.toFixed(1)}° from straight down`;
}

function onState(s) {
  app.state = s;
  const badge = $('mode');
  badge.textContent = s.mode;
  badge.className = 'badge ' + s.mode;
  $('reason').textContent = s.reason || (s.controller.mode === 'fallback' ? s.controller.reason : '');
  $('reason').title = $('reason').textContent;
  const fits = app.robot && s.q.length === app.robot.joints.length;
  if (robot3d && fits) app.robot.joints.forEach((j, i) => robot3d.setJointValue(j.name, s.q[i]));
  if (fits) followJoints(s.q);
  const tip = s.tips[teachFrame()];
  handle.visible = s.mode === 'teaching' && !!app.rig && app.rig.modules.length > 0 && !!tip;
  if (tip && !app.dragging) handle.position.set(...tip.position);
  if (tip && app.dragging) {
    band.geometry.setFromPoints([new THREE.Vector3(...tip.position), handle.position.clone()]);
    const d = app.drags[app.drags.length - 1];
    const speed = Math.max(...s.v.map(Math.abs));
    if (speed > d.vmax) { d.vmax = speed; d.vmaxAt = { t: s.time, tip: tip.position, handle: handle.position.toArray(), q: s.q, v: s.v }; }
    if (tip.position[2] < d.zmin) { d.zmin = tip.position[2]; d.zminAt = { t: s.time, tip: tip.position, handle: handle.position.toArray(), q: s.q }; }
    if (fits) d.limitMargin = Math.min(d.limitMargin, ...app.robot.joints.map((j, i) => Math.min(s.q[i] - j.lower, j.upper - s.q[i])));
  }
  readout(s);
  if (!$('gains').children.length) fillGains(s.controller.stiffness, s.controller.damping_ratio);
  if (s.mode === 'drawing' && tip) {
    const p = new THREE.Vector3(...tip.position);
    if (!app.trace.length || app.trace[app.trace.length - 1].distanceTo(p) > 0.0005) { app.trace.push(p); drawOverlay(); }
  }
  if (s.mode === 'running') app.history.ran = true;
  applyRules();
  guideSteps();
}

async function onEvent(e) {
  if (e.event === 'design') { if (app.onDesign) app.onDesign(e); if (!e.done) return; }
  log(`t = ${e.time.toFixed(3)} s  ${e.message}`, ['fault', 'refused', 'held'].includes(e.event) || e.arrived === false ? 'bad' : '');
  if (e.event === 'reconfigured') {  // what a person reads first; the 3D model last
    app.history.reconfigured.push(e);
    await loadRobot();
    await loadTeach();
    await reevaluate('the robot changed');
    await loadModel();
  }
  if (e.event === 'rig') await loadBuild();
  if (e.event === 'recorded' || e.event === 'sheet') await loadTeach();
  if (e.event === 'sheet') app.history.sheets.push({ dof: e.taught_with && e.taught_with.dof, version: app.robot.model_version });
  if (e.event === 'arrived' && app.moveControl === $('btn-home')) app.homed = e.arrived;
  if (e.event === 'arrived' && app.moveControl) {
    const b = app.moveControl;
    say(b, e.message, e.arrived ? 'ok' : 'bad');
    setTimeout(() => { if (whyOf(b.id) && whyOf(b.id).textContent === e.message) say(b, ''); }, 15000);  // said, then out of the way
    app.moveControl = null;
  }
  if (e.event === 'drawing_done') {
    await pollDrawing();
    app.history.drawings.push({ dof: app.robot.dof, max: e.max_xy_error_mm });
    say($('btn-draw'), e.message, 'ok');
  }
  applyRules();
  guideSteps();
}

// ---------------------------------------------------------------- drawing and plots
let errPlot = null;
function clearPlots() {
  const c = $('sheetplot');
  c.getContext('2d').clearRect(0, 0, c.width, c.height);
  if (errPlot) errPlot.setData([[], []]);
  $('progress').value = 0;
  $('errors').textContent = '';
}

function plotDrawing(p) {
  const c = $('sheetplot'), g = c.getContext('2d');
  g.clearRect(0, 0, c.width, c.height);
  const s = app.sheet;
  if (!s) return;
  const k = Math.min((c.width - 20) / s.width, (c.height - 20) / s.height);
  const X = (u) => 10 + u * k, Y = (v) => c.height - 10 - v * k;
  g.strokeStyle = '#8a6d00'; g.strokeRect(X(0), Y(s.height), s.width * k, s.height * k);
  const line = (pts, colour, dash) => {
    g.strokeStyle = colour; g.setLineDash(dash); g.beginPath();
    let pen = false;
    for (const q of pts) {
      if (q[0] === null) { pen = false; continue; }
      if (pen) g.lineTo(X(q[0]), Y(q[1])); else g.moveTo(X(q[0]), Y(q[1]));
      pen = true;
    }
    g.stroke(); g.setLineDash([]);
  };
  line(p.reference, '#2a5db0', [4, 3]);
  line(p.actual, '#d0302f', []);
  const t = [], err = [];
  const dt = app.drawing.duration_s / Math.max(1, p.reference.length);
  p.reference.forEach((r, i) => {
    const a = p.actual[i];
    if (a && r[0] !== null && a[0] !== null) { t.push(i * dt); err.push(1000 * Math.hypot(a[0] - r[0], a[1] - r[1])); }
  });
  const opts = { width: Math.max(300, $('errplot').clientWidth), height: 250, scales: { x: { time: false } },
    series: [{ label: 't [s]' }, { label: 'x-y error [mm]', stroke: '#d0302f' }], axes: [{ label: 's' }, { label: 'mm' }] };
  if (errPlot) errPlot.setData([t, err]); else errPlot = new uPlot(opts, [t, err], $('errplot'));
  $('progress').value = p.progress;
  $('errors').textContent = p.max_xy_error_mm === null ? '' : `x-y error: max ${p.max_xy_error_mm.toFixed(2)} mm, RMS ${p.rms_xy_error_mm.toFixed(2)} mm`;
}

async function pollDrawing() {
  if (!app.drawing) return;
  const p = await api('GET', `/drawing/${app.drawing.id}`);
  app.lastProgress = p;
  plotDrawing(p);
}
setInterval(() => { if (app.state && app.state.mode === 'drawing') act('progress', pollDrawing); }, 250);

// a verdict holds for one robot, one sheet and one drawing: anything else clears it
function forgetDrawing(why) {
  app.epoch = (app.epoch || 0) + 1;  // a preview on its way is for what was: its answer is dropped
  app.drawing = null;
  app.verdict = null;
  app.trace = [];
  $('verdict').textContent = why;
  $('verdict').className = '';
  clearPlots();
  drawOverlay();
  applyRules();
}

function drawingRequest() {
  const size = $('size').value ? +$('size').value : null;
  const file = $('svgfile').files[0];
  return file ? file.text().then((svg) => ({ svg, size_mm: size })) : Promise.resolve({ shape: $('shape').value, size_mm: size });
}

async function preview() {
  const body = await drawingRequest();
  const epoch = app.epoch;
  const d = await act('preview', () => api('POST', '/drawing', body), $('btn-preview'));
  if (!d || epoch !== app.epoch) return;
  app.drawing = d;
  app.verdict = { reachable: d.reachable, reason: d.reason, version: app.robot.model_version };
  app.trace = [];
  $('verdict').textContent = d.reachable ? `reachable by the ${app.robot.dof}-DOF robot: ${d.duration_s.toFixed(1)} s of drawing`
    : `not reachable by the ${app.robot.dof}-DOF robot: ${d.reason}`;
  $('verdict').className = d.reachable ? 'ok' : 'bad';
  drawOverlay();
  clearPlots();
  plotDrawing({ reference: d.preview.flatMap((s) => [...s, [null, null]]), actual: [], progress: 0, max_xy_error_mm: null });
  applyRules();
}

async function reevaluate(why) {  // after a change of the robot: the same drawing, checked again
  const had = app.drawing;
  forgetDrawing(`${why}: preview the drawing again`);
  if (had && app.sheet) {
    $('verdict').textContent = `${why}: checking the drawing again…`;
    await preview();
  }
}

// ---------------------------------------------------------------- controls
for (const v of Object.keys(VIEWS)) $('view-' + v).onclick = () => setView(v);
control('btn-hold', 'hold', () => api('POST', '/mode', { mode: 'held' }));
control('btn-run', 'run', () => api('POST', '/mode', { mode: 'running' }));
control('btn-teach', 'teach', () => api('POST', '/mode', { mode: 'teaching' }));
const move = (id, what, request) => control(id, what, async () => {  // a move says how it ended, next to its control
  const body = request();
  const r = await api('POST', body.frame ? '/reference' : '/pose', body);
  app.moveControl = $(id);
  say(app.moveControl, `moving (${r.duration_s.toFixed(1)} s)…`, 'ok');
  return r;
});
move('btn-home', 'home', () => ({ home: true }));
move('btn-pose', 'joint move', () => { app.jointsEdited = false; return { q: [...$('joints').querySelectorAll('input')].map((i) => +i.value) }; });
move('btn-go', 'Cartesian move', () => ({
  frame: $('gframe').value || teachFrame(), position: ['gx', 'gy', 'gz'].map((k) => +$(k).value / 1000), axis: $('gdown').checked ? [0, 0, -1] : null }));
control('btn-gains', 'gains', () => api('PUT', '/controller/gains', {
  stiffness: [...$('gains').querySelectorAll('input')].map((i) => +i.value), damping_ratio: +$('zeta').value }));
control('btn-record', 'record', () => api('POST', '/teach/record'));
control('btn-undo', 'undo', () => api('DELETE', '/teach/last'));
control('btn-clear', 'clear', () => api('DELETE', '/teach'));
control('btn-sheet', 'sheet', () => api('POST', '/teach/sheet'));
$('btn-preview').addEventListener('click', () => { const why = RULES['btn-preview'](); if (why) say($('btn-preview'), why); else preview(); });
control('btn-draw', 'draw', async () => { app.trace = []; clearPlots(); return api('POST', `/drawing/${app.drawing.id}/run`); });
for (const id of ['shape', 'size', 'svgfile']) $(id).addEventListener('change', () => forgetDrawing('a new drawing: preview it'));
const rigChange = (kind) => () => {
  const [parent, connector] = $('bconn').value.split('.');
  return api('POST', `/rig/${kind}`, { label: $('blabel').value, module: $('bmodule').value, parent, connector });
};
control('btn-mount', 'mount', () => api('PUT', `/modules/${$('mserial').value}/mount`, { omega_deg: +$('momega').value }));
control('btn-plug', 'plug', rigChange('plug'));
control('btn-insert', 'insert', rigChange('insert'));
$('shape').innerHTML = ['star', 'square', 'circle', 'house', 'star_in_circle'].map((s) => `<option>${s}</option>`).join('');

// ---------------------------------------------------------------- the guided experiment
// The paper's steps, the current one marked, and the control to use next outlined.
function stepsNow() {
  const h = app.history, s = app.state, r = app.robot;
  const grown = h.reconfigured.some((e) => e.dof > e.dof_before);
  const after = (list) => list.filter((x) => grown && x.dof === (r && r.dof));
  const points = nPoints();
  const teachNext = () => (s.mode !== 'teaching' ? ['btn-teach', 'press Teach'] : points < 3
    ? [app.dragging ? 'btn-record' : 'view', `drag the orange ball to a corner, wait until the pen rests, let go, Record (${points} of 3)`]
    : ['btn-sheet', 'three points recorded']);
  const drawNext = () => (s.mode === 'teaching' || s.mode === 'held' ? ['btn-run', 'press Run'] : !app.verdict ? ['btn-preview', 'choose a drawing, Preview']
    : s.mode === 'drawing' ? ['progress', 'drawing…'] : ['btn-draw', 'press Draw']);
  return [
    ['build', !!r, ['summary', 'the robot on the bus was discovered: χ, φ and the 3D model']],
    ['run', h.ran, ['btn-run', 'press Run: the controller holds the arm']],
    ['teach', h.sheets.length > 0 || points >= 3, teachNext()],
    ['sheet', h.sheets.length > 0, ['btn-sheet', 'press Make sheet']],
    ['draw', h.drawings.length > 0, drawNext()],
    ['add a module', grown, s.mode === 'running' && !app.homed ? ['btn-home', 'press Home, so that the longer arm will clear the table']
      : ['btn-insert', 'Build panel: insert a joint module (e.g. joint_elbow_m on fore_link.output, before the wrist)']],
    ['teach', after(h.sheets).length > 0, points >= 3 && h.sheets.length && s.mode === 'teaching' ? ['btn-sheet', 'press Make sheet'] : teachNext()],
    ['draw', after(h.drawings).length > 0, drawNext()],
  ];
}

let outlined = null;
function guideSteps() {
  if (!app.state || !app.robot) return;
  const steps = stepsNow();
  const current = steps.findIndex(([, done]) => !done);
  $('steps').innerHTML = steps.map(([name, done], i) => `<li class="${done ? 'done' : i === current ? 'now' : ''}">${name}</li>`).join('');
  const [target, hint] = current < 0 ? [null, 'the experiment is done: build another robot, or draw again'] : steps[current][2];
  $('stephint').textContent = hint;
  app.step = current < 0 ? 'done' : `${current + 1}:${steps[current][0]}`;
  if (outlined && outlined.id !== target) outlined.classList.remove('next');
  outlined = target ? $(target) : null;
  if (outlined) outlined.classList.add('next');
}

// ---------------------------------------------------------------- stream
function connect() {
  const ws = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/api/v1/stream`);
  ws.onopen = () => { $('link').textContent = 'live'; $('link').className = 'badge on'; };
  ws.onclose = () => {
    $('link').textContent = 'offline'; $('link').className = 'badge off';
    $('mode').textContent = 'unknown'; $('mode').className = 'badge';
    $('mode').title = 'the server is gone: the robot\'s mode is not known here';
    app.state = app.state && { ...app.state, mode: 'offline' };
    applyRules();
    setTimeout(connect, 1000);
  };
  ws.onmessage = (m) => {
    const msg = JSON.parse(m.data);
    if (msg.type === 'state') onState(msg); else onEvent(msg);
  };
}

(async () => {
  setView('3d');
  await loadRobot();
  await loadModel();
  await loadTeach();
  forgetDrawing('choose a drawing and Preview: the verdict says whether this robot reaches it');
  connect();
  app.ready = true;
})();
