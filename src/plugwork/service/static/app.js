// plugwork web app: topology, 3D robot, controls, teaching, drawing, build panel, events.
// Talks only to the service's /api/v1 (token from the page's URL) and its WebSocket stream.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import { TransformControls } from 'three/examples/jsm/controls/TransformControls.js';
import URDFLoader from 'urdf-loader';

const token = new URLSearchParams(location.search).get('token');
const $ = (id) => document.getElementById(id);
const COLOURS = { base: '#6c757d', joint: '#2a5db0', link: '#e0a100', hub: '#1f9a8a', end_effector: '#b02a6a' };
const HAND_STIFFNESS = 800, HAND_FORCE = 60;  // N/m and N: the simulated hand behind the drag handle

const app = { robot: null, state: null, sheet: null, drawing: null, trace: [], jointsSet: false, dragging: false, rig: null };
window.plugwork = app;  // for the browser tests and the curious
export { app, api, act, log, scene };

async function api(method, path, body) {
  const r = await fetch('/api/v1' + path, {
    method, headers: { Authorization: 'Bearer ' + token, 'Content-Type': 'application/json' },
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

async function act(what, fn) {
  try { const r = await fn(); return r; } catch (e) { log(`${what} refused: ${e.message}`, 'bad'); return null; }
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
const grid = new THREE.GridHelper(2.4, 24, '#b8c0cc', '#dde2ea');
grid.rotation.x = Math.PI / 2;
scene.add(grid);
const handle = new THREE.Mesh(new THREE.SphereGeometry(0.022), new THREE.MeshStandardMaterial({ color: '#ff8c1a' }));
scene.add(handle);
const gizmo = new TransformControls(camera, renderer.domElement);
gizmo.setSize(0.7);
gizmo.attach(handle);
const gizmoHelper = gizmo.getHelper ? gizmo.getHelper() : gizmo;
scene.add(gizmoHelper);
gizmo.addEventListener('dragging-changed', (e) => { orbit.enabled = !e.value; setDragging(e.value); });
const overlay = new THREE.Group();
scene.add(overlay);
let robot3d = null;

const VIEWS = { '3d': [[1.9, -1.5, 1.4], [0.45, 0, 0.45]], top: [[0.5, 0.0001, 2.6], [0.5, 0, 0]], front: [[0.5, -2.6, 0.5], [0.5, 0, 0.5]] };
function setView(name) {
  const [eye, target] = VIEWS[name];
  camera.position.set(...eye);
  orbit.target.set(...target);
  orbit.update();
  // in a flat view the handle moves in the drawing plane only (no axis pointing at the eye)
  gizmo.showX = true; gizmo.showY = name !== 'front'; gizmo.showZ = name !== 'top';
}
app.setView = setView;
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
}
new ResizeObserver(resize).observe(view);

function render() {
  requestAnimationFrame(render);
  orbit.update();
  renderer.render(scene, camera);
}
render();

async function loadModel() {
  const urdf = await api('GET', '/robot/urdf');
  const loader = new URDFLoader();
  loader.parseVisual = true;
  loader.parseCollision = false;
  const model = loader.parse(urdf);
  model.traverse((c) => { if (c.isMesh) { c.castShadow = false; } });
  if (robot3d) scene.remove(robot3d);
  robot3d = model;
  robot3d.name = 'robot';
  scene.add(robot3d);
}

let handTimer = null;
function setDragging(on) {
  app.dragging = on;
  clearInterval(handTimer);
  if (on) {
    handTimer = setInterval(pushHand, 50);
  } else {
    app.released = act('hand', () => api('POST', '/rig/hand', { frame: 'ee_A', force: [0, 0, 0] }));
  }
}

function pushHand() {
  const tip = app.state && app.state.tips.ee_A;
  if (!tip) return;
  const d = handle.position.clone().sub(new THREE.Vector3(...tip.position)).multiplyScalar(HAND_STIFFNESS);
  if (d.length() > HAND_FORCE) d.setLength(HAND_FORCE);
  act('hand', () => api('POST', '/rig/hand', { frame: 'ee_A', force: [d.x, d.y, d.z] }));
}

function sheetPoint(sheet, u, v, lift = 0) {
  const p = new THREE.Vector3(...sheet.origin);
  p.addScaledVector(new THREE.Vector3(...sheet.x), u).addScaledVector(new THREE.Vector3(...sheet.y), v)
    .addScaledVector(new THREE.Vector3(...sheet.z), lift);
  return p;
}

function drawOverlay() {
  overlay.clear();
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

function drawTree(svg, nodes, parentOf, label, colour, edgeLabel) {
  const { pos, width, depth } = layoutTree(nodes, parentOf);
  const W = svg.clientWidth || 310, dy = Math.max(24, Math.min(40, 560 / depth)), dx = W / (width + 0.5);
  svg.setAttribute('viewBox', `0 0 ${W} ${depth * dy + 20}`);
  svg.style.height = `${depth * dy + 20}px`;
  const xy = (id) => [(pos[id][0] + 0.75) * dx, pos[id][1] * dy + 14];
  let out = '';
  for (const n of nodes) {
    const p = parentOf(n);
    if (p === null || !(p in pos)) continue;
    const [x1, y1] = xy(p), [x2, y2] = xy(n.id);
    out += `<line x1="${x1}" y1="${y1}" x2="${x2}" y2="${y2}" stroke="#9aa3b5"/>`;
    const el = edgeLabel(n);
    if (el) out += `<text x="${(x1 + x2) / 2 + 3}" y="${(y1 + y2) / 2}" fill="#556">${el}</text>`;
  }
  for (const n of nodes) {
    const [x, y] = xy(n.id);
    out += `<g class="node" data-id="${n.id}"><rect x="${x - 31}" y="${y - 8}" width="62" height="16" rx="4" fill="${colour(n)}"/>`
      + `<text x="${x}" y="${y + 3.5}" fill="#fff" text-anchor="middle">${label(n)}</text></g>`;
  }
  svg.innerHTML = out;
}

function drawTopology() {
  const r = app.robot;
  const typeOfPos = {}, typeOfModule = {};
  for (const m of r.modules) { m.positions.forEach((p) => { typeOfPos[p] = m.type; }); typeOfModule[m.label] = m.type; }
  drawTree($('chi'), r.network.map((s) => ({ ...s, id: s.position })), (s) => (s.parent === 0 ? null : s.parent),
    (s) => `#${s.position} ·${s.open_ports.join(',')}`, (s) => COLOURS[typeOfPos[s.position]] || '#444',
    (s) => (s.parent_port === null ? '' : `p${s.parent_port}`));
  const parentBody = {}, edgeOf = {};
  for (const e of r.edges) { parentBody[e.child] = e.parent; edgeOf[e.child] = e; }
  const bodies = r.bodies.map((b) => ({ ...b, id: b.name }));
  drawTree($('phi'), bodies, (b) => parentBody[b.name] ?? null,
    (b) => b.name.replace('_proximal', '·p').replace('_distal', '·d').slice(0, 11),
    (b) => COLOURS[typeOfModule[b.module]] || '#444', (b) => (edgeOf[b.name] && edgeOf[b.name].kind !== 'fixed' ? '⟳' : ''));
  $('legend').innerHTML = Object.entries(COLOURS).map(([k, c]) => `<span><i style="background:${c}"></i>${k}</span>`).join('');
}

// ---------------------------------------------------------------- panels
function fillJoints() {
  const r = app.robot;
  const s = app.state && app.state.q.length === r.joints.length ? app.state : null;  // a state of the model before a change: wait
  $('joints').innerHTML = r.joints.map((j, i) => `<label>${j.name}<input type="range" min="${j.lower}" max="${j.upper}" step="0.01"
     value="${s ? s.q[i] : r.home[i]}" data-i="${i}"><span>${(s ? s.q[i] : r.home[i]).toFixed(2)}</span></label>`).join('');
  for (const input of $('joints').querySelectorAll('input')) input.oninput = () => { input.nextSibling.textContent = (+input.value).toFixed(2); };
  app.jointsSet = !!s;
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
    `<option value="${m.serial}">${m.label} (${m.module}, serial ${m.serial}, Ω ${m.omega_deg.toFixed(0)}°)</option>`).join('');
  await loadModel();
  fillJoints();
  await loadBuild();
}

async function loadBuild() {
  const cat = await api('GET', '/catalog');
  app.rig = cat.rig;
  $('build').style.display = cat.rig.modules.length ? '' : 'none';
  $('bmodule').innerHTML = cat.modules.map((m) => `<option value="${m.name}">${m.name} (${m.kind})</option>`).join('');
  $('bconn').innerHTML = cat.rig.free_connectors.map((c) => `<option value="${c.parent}.${c.connector}">${c.parent}.${c.connector}</option>`).join('')
    + cat.rig.modules.filter((m) => m.parent).map((m) => `<option value="${m.parent}.${m.connector}">${m.parent}.${m.connector} (before ${m.label})</option>`).join('');
  $('modules').innerHTML = cat.rig.modules.map((m) => `<li>${m.label} <small>${m.module}${m.parent ? ' on ' + m.parent + '.' + m.connector : ''}</small>`
    + (m.parent ? `<button data-label="${m.label}">unplug</button>` : '') + '</li>').join('');
  for (const b of $('modules').querySelectorAll('button')) b.onclick = () => act('unplug', () => api('POST', '/rig/unplug', { label: b.dataset.label }));
}

async function loadTeach() {
  const t = await api('GET', '/teach');
  $('points').innerHTML = t.points.map((p) => `<li>${p.position.map((x) => (1000 * x).toFixed(1)).join(', ')} mm</li>`).join('');
  app.sheet = t.sheet;
  $('sheetinfo').textContent = t.sheet ? `sheet ${(1000 * t.sheet.width).toFixed(0)} × ${(1000 * t.sheet.height).toFixed(0)} mm` : 'no sheet yet';
  drawOverlay();
}

function onState(s) {
  app.state = s;
  const badge = $('mode');
  badge.textContent = s.mode;
  badge.className = 'badge ' + s.mode;
  $('reason').textContent = s.reason || (s.controller.mode === 'fallback' ? s.controller.reason : '');
  if (robot3d && app.robot && s.q.length === app.robot.joints.length) app.robot.joints.forEach((j, i) => robot3d.setJointValue(j.name, s.q[i]));
  const tip = s.tips.ee_A;
  handle.visible = gizmo.enabled = s.mode === 'teaching' && !!app.rig && app.rig.modules.length > 0;
  gizmoHelper.visible = handle.visible;
  if (tip && !app.dragging) handle.position.set(...tip.position);
  if (app.robot && !app.jointsSet) fillJoints();
  if (!$('gains').children.length) fillGains(s.controller.stiffness, s.controller.damping_ratio);
  if (s.mode === 'drawing' && tip) {
    const p = new THREE.Vector3(...tip.position);
    if (!app.trace.length || app.trace[app.trace.length - 1].distanceTo(p) > 0.0005) { app.trace.push(p); drawOverlay(); }
  }
}

async function onEvent(e) {
  if (e.event === 'design') { if (app.onDesign) app.onDesign(e); if (!e.done) return; }
  const extra = e.reason ? `: ${e.reason}` : e.dof !== undefined ? `: ${e.dof_before ?? ''}${e.dof_before !== undefined ? ' -> ' : ''}${e.dof} DOF` : '';
  log(`t=${e.time.toFixed(2)} s ${e.event}${extra}`, e.event === 'fault' || e.event === 'refused' ? 'bad' : '');
  if (e.event === 'reconfigured') { app.jointsSet = false; app.drawing = null; app.sheet = null; await loadRobot(); await loadTeach(); }
  if (e.event === 'rig') await loadBuild();
  if (e.event === 'recorded' || e.event === 'sheet') await loadTeach();
  if (e.event === 'drawing_done') { await pollDrawing(); log(`drawing done: max ${e.max_xy_error_mm.toFixed(2)} mm, RMS ${e.rms_xy_error_mm.toFixed(2)} mm`); }
}

// ---------------------------------------------------------------- drawing and plots
let errPlot = null;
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
    series: [{ label: 't [s]' }, { label: 'x-y error [mm]', stroke: '#d0302f' }], axes: [{}, { label: 'mm' }] };
  if (errPlot) errPlot.setData([t, err]); else errPlot = new uPlot(opts, [t, err], $('errplot'));
  $('progress').value = p.progress;
  $('errors').textContent = p.max_xy_error_mm === null ? '' : `max ${p.max_xy_error_mm.toFixed(2)} mm, RMS ${p.rms_xy_error_mm.toFixed(2)} mm (x-y)`;
}

async function pollDrawing() {
  if (!app.drawing) return;
  const p = await api('GET', `/drawing/${app.drawing.id}`);
  app.lastProgress = p;
  plotDrawing(p);
}
setInterval(() => { if (app.state && app.state.mode === 'drawing') act('progress', pollDrawing); }, 250);

async function preview() {
  const size = $('size').value ? +$('size').value : null;
  const file = $('svgfile').files[0];
  const body = file ? { svg: await file.text(), size_mm: size } : { shape: $('shape').value, size_mm: size };
  const d = await act('preview', () => api('POST', '/drawing', body));
  if (!d) return;
  app.drawing = d;
  app.trace = [];
  $('verdict').textContent = d.reachable ? `reachable: ${d.duration_s.toFixed(1)} s of drawing` : `not reachable: ${d.reason}`;
  $('verdict').className = d.reachable ? 'ok' : 'bad';
  $('btn-draw').disabled = !d.reachable;
  drawOverlay();
  plotDrawing({ reference: d.preview.flatMap((s) => [...s, [null, null]]), actual: [], progress: 0, max_xy_error_mm: null });
}

// ---------------------------------------------------------------- controls
for (const v of Object.keys(VIEWS)) $('view-' + v).onclick = () => setView(v);
$('btn-go').onclick = () => act('reference', () => api('POST', '/reference', {
  frame: 'ee_A', position: ['gx', 'gy', 'gz'].map((k) => +$(k).value / 1000), axis: $('gdown').checked ? [0, 0, -1] : null }));
$('btn-hold').onclick = () => act('hold', () => api('POST', '/mode', { mode: 'held' }));
$('btn-run').onclick = () => act('run', () => api('POST', '/mode', { mode: 'running' }));
$('btn-teach').onclick = () => act('teach', () => api('POST', '/mode', { mode: 'teaching' }));
$('btn-home').onclick = () => act('home', () => api('POST', '/pose', { home: true }));
$('btn-pose').onclick = () => act('pose', () => api('POST', '/pose', { q: [...$('joints').querySelectorAll('input')].map((i) => +i.value) }));
$('btn-gains').onclick = () => act('gains', () => api('PUT', '/controller/gains', {
  stiffness: [...$('gains').querySelectorAll('input')].map((i) => +i.value), damping_ratio: +$('zeta').value }));
$('btn-record').onclick = () => act('record', () => api('POST', '/teach/record'));
$('btn-clear').onclick = () => act('clear', async () => { await api('DELETE', '/teach'); await loadTeach(); });
$('btn-sheet').onclick = () => act('sheet', () => api('POST', '/teach/sheet'));
$('btn-preview').onclick = preview;
$('btn-draw').onclick = () => act('draw', async () => { app.trace = []; await api('POST', `/drawing/${app.drawing.id}/run`); });
const rigChange = (kind) => {
  const [parent, connector] = $('bconn').value.split('.');
  return act(kind, () => api('POST', `/rig/${kind}`, { label: $('blabel').value, module: $('bmodule').value, parent, connector }));
};
$('btn-mount').onclick = () => act('mount', () => api('PUT', `/modules/${$('mserial').value}/mount`, { omega_deg: +$('momega').value }));
$('btn-plug').onclick = () => rigChange('plug');
$('btn-insert').onclick = () => rigChange('insert');
$('shape').innerHTML = ['star', 'square', 'circle', 'house', 'star_in_circle'].map((s) => `<option>${s}</option>`).join('');

// ---------------------------------------------------------------- stream
function connect() {
  const ws = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/api/v1/stream?token=${encodeURIComponent(token)}`);
  ws.onopen = () => { $('link').textContent = 'live'; $('link').className = 'badge on'; };
  ws.onclose = () => { $('link').textContent = 'offline'; $('link').className = 'badge off'; setTimeout(connect, 1000); };
  ws.onmessage = (m) => {
    const msg = JSON.parse(m.data);
    if (msg.type === 'state') onState(msg); else onEvent(msg);
  };
}

(async () => {
  await loadRobot();
  await loadTeach();
  connect();
  app.ready = true;
})();
