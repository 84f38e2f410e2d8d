// plugwork web app, the module panel: one unit of the robot as the module store knows it (its
// history, the parameters identified on it), for a joint unit its friction as torque against
// speed (the catalog's law dashed, the identified one, which the controller's feedforward uses,
// in red, each term with its spread), and an identification of the whole robot started here.
import { $, api, app, control, el, fillSelect, log, needsRunning } from '/static/ui.js';

let plot = null;
const pct = (x) => `${(100 * x).toFixed(0)} %`;

function lawLine(name, law) {
  const pm = (t) => (law.std[t] !== undefined ? ` ± ${law.std[t].toPrecision(2)}` : '');
  const parts = [`viscous ${law.viscous.toFixed(3)}${pm('viscous')} N m s/rad`, `Coulomb ${law.coulomb.toFixed(3)}${pm('coulomb')} N m`];
  if (law.terms.includes('offset')) parts.push(`offset ${law.offset.toFixed(3)}${pm('offset')} N m`);
  if (law.terms.includes('stribeck')) parts.push(`Stribeck ${law.stribeck.toFixed(3)}${pm('stribeck')} N m (falls off by ${law.stribeck_velocity.toFixed(2)} rad/s)`);
  if (law.terms.includes('load')) parts.push(`load ${law.load.toFixed(3)}${pm('load')} N m per N m`);
  return el('div', {}, el('b', {}, name), `: ${parts.join(', ')}`);
}

function historyLines(u) {
  const h = u.history;
  if (!u.store) return [el('div', {}, 'this service keeps no module store: no history')];
  if (!h) return [el('div', {}, `the store (${u.store}) has not seen this unit yet`)];
  const last = h.identifications.at(-1);
  return [
    el('div', {}, el('b', {}, `${u.label}`), ` ${u.module} (${u.kind}), serial ${u.serial}`),
    el('div', {}, `seen first ${h.first_seen}, last ${h.last_seen}, on ${h.robots.length} robot(s): ${h.robots.join(', ')}`),
    el('div', {}, `${(h.operation_s / 3600).toFixed(2)} h in operation; peak torque ${pct(h.peak_torque_ratio)} of its limit`),
    el('div', {}, h.faults.length ? `${h.faults.length} fault(s), the last ${h.faults.at(-1).time}: ${h.faults.at(-1).what}` : 'no faults'),
    el('div', {}, last ? `${h.identifications.length} identification(s), the last ${last.time} on ${last.robot} (${last.kind}, ${last.fit.outcome || 'done'}, ${last.fit.samples} samples)`
      : 'never identified'),
  ];
}

function parameterLines(p) {
  if (!p) return [];
  const lines = [];
  if (p.actuator) {
    const a = p.actuator;
    lines.push(el('div', {}, el('b', {}, 'drive'), `: torque gain ${a.gain.toFixed(4)} ± ${a.gain_std.toPrecision(2)}, sensor offset ${a.sensor_offset.toFixed(3)} N m, delay ${a.delay_cycles} cycle(s)`));
  }
  for (const b of p.bodies) {
    const which = b.identified.length ? `the data determined ${b.identified.join(', ')}` : 'the data determined none of it (kept near the catalog\'s)';
    lines.push(el('div', {}, el('b', {}, b.part), `: ${b.mass.toFixed(3)} kg, centre of mass (${b.com.map((x) => (1000 * x).toFixed(1)).join(', ')}) mm; ${which}`));
  }
  if (p.payload) lines.push(el('div', {}, el('b', {}, 'payload'), `: ${p.payload.mass.toFixed(3)} ± ${p.payload.mass_std.toFixed(3)} kg`));
  return lines;
}

async function drawFriction(serial) {
  const f = await api('GET', `/modules/${serial}/friction`);
  app.friction = f;
  const series = [{ label: 'speed' },
    { label: `catalog (${f.module})`, stroke: '#6c757d', dash: [6, 4], width: 1.5 }];
  const data = [f.velocity, f.catalog_torque];
  if (f.identified_torque) {
    series.push({ label: `identified on unit ${f.serial}`, stroke: '#d0302f', width: 2 });
    data.push(f.identified_torque);
  }
  // speeds on an asinh axis: linear within a few hundredths of a rad/s, where Coulomb's step and
  // Stribeck's bump are, logarithmic out to the joint's limit
  plot = app.frictionPlot = new uPlot({ width: Math.max(300, $('fplot').clientWidth), height: 220, legend: { live: false },
    scales: { x: { time: false, distr: 4, asinh: 0.02 } }, series,
    axes: [{ label: 'speed [rad/s]' }, { label: 'friction torque [N m]' }] }, data, $('fplot'));
  $('finfo').replaceChildren(lawLine('catalog', f.catalog), f.identified ? lawLine('identified', f.identified)
    : el('div', {}, "not identified on this unit: the controller uses the catalog's law (Identify below fits one)"));
}

async function show() {
  const serial = $('userial').value;
  if (!serial || !$('modulepanel').open) return;
  const u = await api('GET', `/modules/${serial}`);
  app.unit = u;
  $('uhistory').replaceChildren(...historyLines(u));
  $('uparams').replaceChildren(...parameterLines(u.identified));
  if (plot) { plot.destroy(); plot = app.frictionPlot = null; }
  $('finfo').replaceChildren();
  if (app.robot.joints.some((j) => String(j.serial) === serial)) await drawFriction(serial);
  else app.friction = null;
}

function fillUnits(robot) {
  fillSelect($('userial'), robot.modules.map((m) => [m.serial, `${m.label}: ${m.module} (serial ${m.serial})`]));
  refresh();
}

const refresh = () => show().catch((e) => log(`module: ${e.message}`, 'bad'));
$('userial').addEventListener('change', refresh);
$('modulepanel').addEventListener('toggle', refresh);

control('btn-identify', 'identify', async () => {
  $('iverdict').textContent = 'exciting the robot…';
  $('iverdict').className = '';
  const r = await api('POST', '/identification', { duration_s: +$('iduration').value });
  const better = r.verdict.filter((v) => v === 'better').length;
  $('iverdict').textContent = `${r.outcome}: ${better} of ${r.joints.length} joints fit held-out data better; ${r.units.length} units kept by serial `
    + `(${r.samples} samples, ${r.rank} of ${r.parameters} directions determined); the robot is held and remodelled with them`;
  $('iverdict').className = 'ok';
  app.identified = r;
  return r;
}, needsRunning);

app.onIdentification = (e) => {
  $('iprogress').value = e.progress;
  if (!e.done) $('iverdict').textContent = e.message;
  else if (e.outcome === 'refused') { $('iverdict').textContent = e.message; $('iverdict').className = 'bad'; }
};

app.onRobot = fillUnits;
if (app.robot) fillUnits(app.robot);
app.modulesReady = true;
