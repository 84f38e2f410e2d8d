// plugwork web app, the robot's controls: its mode, moves (home, joints, a Cartesian target for
// the picked chain), gains, the simulated rig's build panel and the modules' mount rotations.
import { $, act, api, app, control, el, fillSelect, needsRunning, say, tip } from '/static/ui.js';

// ---------------------------------------------------------------- joints and gains
export function fillJoints() {
  const r = app.robot;
  const s = app.state && app.state.q.length === r.joints.length ? app.state : null;
  $('joints').replaceChildren(...r.joints.map((j, i) => {
    const value = s ? s.q[i] : r.home[i];
    const shown = el('span', {}, value.toFixed(3));
    const input = el('input', { type: 'range', min: j.lower, max: j.upper, step: 0.01, value, 'data-i': i });
    input.oninput = () => { app.jointsEdited = true; shown.textContent = (+input.value).toFixed(3); };
    return el('label', {}, j.name, input, shown);
  }));
  app.jointsEdited = false;
}

export function followJoints(q) {  // the sliders show the arm, unless the person is setting a pose
  if (app.jointsEdited) return;
  const inputs = $('joints').querySelectorAll('input');
  if (inputs.length !== q.length) return;
  inputs.forEach((input, i) => {
    if (document.activeElement === input || Math.abs(+input.value - q[i]) < 5e-4) return;
    input.value = q[i];
    input.nextSibling.textContent = q[i].toFixed(3);
  });
}

export function fillGains(k, z) {
  const names = ['x N/m', 'y N/m', 'z N/m', 'roll', 'pitch', 'yaw'];
  $('gains').replaceChildren(...names.map((n, i) => el('label', {}, n, el('input', { type: 'number', 'data-i': i, value: k[i], step: 10, min: 0 }))));
  $('zeta').value = z;
}

// ---------------------------------------------------------------- the rig and the mounts
export async function loadBuild() {
  const cat = await api('GET', '/catalog');
  app.rig = cat.rig;
  $('build').style.display = cat.rig.modules.length ? '' : 'none';
  fillSelect($('bmodule'), cat.modules.map((m) => [m.name, `${m.name} (${m.kind})`]));
  fillSelect($('bconn'), [...cat.rig.free_connectors.map((c) => [`${c.parent}.${c.connector}`, `${c.parent}.${c.connector}`]),
    ...cat.rig.modules.filter((m) => m.parent).map((m) => [`${m.parent}.${m.connector}`, `${m.parent}.${m.connector} (before ${m.label})`])]);
  $('modules').replaceChildren(...cat.rig.modules.map((m) => {
    const unplug = m.parent ? el('button', { id: `unplug-${m.label}` }, 'unplug') : null;
    if (unplug) unplug.onclick = () => act('unplug', () => api('POST', '/rig/unplug', { label: m.label }), unplug);
    return el('li', {}, `${m.label} `, el('small', {}, m.module + (m.parent ? ` on ${m.parent}.${m.connector}` : '')), unplug);
  }));
}

export function fillMounts(robot) {
  fillSelect($('mserial'), robot.modules.filter((m) => m.parent).map((m) =>
    [m.serial, `${m.label} (${m.module}, serial ${m.serial}, Ω ${m.omega_deg.toFixed(0)}°)`]));
}

// ---------------------------------------------------------------- controls
const connected = () => (app.state ? '' : 'not connected to the robot');
control('btn-hold', 'hold', () => api('POST', '/mode', { mode: 'held' }), connected);
control('btn-run', 'run', () => api('POST', '/mode', { mode: 'running' }),
  () => (!app.state ? 'not connected to the robot' : app.state.mode === 'fault' ? 'the robot is in fault: press Hold first' : ''));
control('btn-teach', 'teach', () => api('POST', '/mode', { mode: 'teaching' }), () => {
  const m = app.state && app.state.mode;
  if (m === 'drawing' || m === 'identifying') return needsRunning();
  if (m === 'fault') return 'the robot is in fault: press Hold first';
  return connected();
});

const move = (id, what, request) => control(id, what, async () => {  // a move says how it ended, next to its control
  const body = request();
  const r = await api('POST', body.frame ? '/reference' : '/pose', body);
  app.moveControl = $(id);
  say(app.moveControl, `moving (${r.duration_s.toFixed(1)} s)…`, 'ok');
  return r;
}, needsRunning);
move('btn-home', 'home', () => ({ home: true }));
move('btn-pose', 'joint move', () => { app.jointsEdited = false; return { q: [...$('joints').querySelectorAll('input')].map((i) => +i.value) }; });
move('btn-go', 'Cartesian move', () => ({
  frame: tip(), position: ['gx', 'gy', 'gz'].map((k) => +$(k).value / 1000), axis: $('gdown').checked ? [0, 0, -1] : null }));
control('btn-gains', 'gains', () => api('PUT', '/controller/gains', {
  stiffness: [...$('gains').querySelectorAll('input')].map((i) => +i.value), damping_ratio: +$('zeta').value }));

const noRig = () => (app.rig && app.rig.modules.length ? '' : 'there is no simulated rig: this robot is on a real bus');
const rigChange = (kind) => () => {
  const [parent, connector] = $('bconn').value.split('.');
  return api('POST', `/rig/${kind}`, { label: $('blabel').value, module: $('bmodule').value, parent, connector });
};
control('btn-plug', 'plug', rigChange('plug'), noRig);
control('btn-insert', 'insert', rigChange('insert'), noRig);
control('btn-mount', 'mount', () => api('PUT', `/modules/${$('mserial').value}/mount`, { omega_deg: +$('momega').value }));
