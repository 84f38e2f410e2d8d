// plugwork web app, friction panel: a joint unit's friction as torque against speed, the
// catalog's law for its module type (dashed) beside the law identified on the unit (the one
// the controller's feedforward uses), with each identified term and its spread.
import { app, api, esc, log } from '/static/app.js';

const $ = (id) => document.getElementById(id);
let plot = null;

function lawText(name, law) {
  const pm = (t) => (law.std[t] !== undefined ? ` ± ${law.std[t].toPrecision(2)}` : '');
  const parts = [`viscous ${law.viscous.toFixed(3)}${pm('viscous')} N m s/rad`, `Coulomb ${law.coulomb.toFixed(3)}${pm('coulomb')} N m`];
  if (law.terms.includes('offset')) parts.push(`offset ${law.offset.toFixed(3)}${pm('offset')} N m`);
  if (law.terms.includes('stribeck')) parts.push(`Stribeck ${law.stribeck.toFixed(3)}${pm('stribeck')} N m (falls off by ${law.stribeck_velocity.toFixed(2)} rad/s)`);
  if (law.terms.includes('load')) parts.push(`load ${law.load.toFixed(3)}${pm('load')} N m per N m`);
  return `<div><b>${name}</b>: ${parts.join(', ')}</div>`;
}

async function show() {
  const serial = $('fserial').value;
  if (!serial || !$('frictionpanel').open) return;
  const f = await api('GET', `/modules/${serial}/friction`);
  app.friction = f;
  const series = [{ label: 'speed' },
    { label: `catalog (${f.module})`, stroke: '#6c757d', dash: [6, 4], width: 1.5 }];
  const data = [f.velocity, f.catalog_torque];
  if (f.identified_torque) {
    series.push({ label: `identified on unit ${f.serial}`, stroke: '#d0302f', width: 2 });
    data.push(f.identified_torque);
  }
  if (plot) plot.destroy();
  // speeds on an asinh axis: linear within a few hundredths of a rad/s, where Coulomb's step and
  // Stribeck's bump are, logarithmic out to the joint's limit
  plot = app.frictionPlot = new uPlot({ width: Math.max(300, $('fplot').clientWidth), height: 220, legend: { live: false },
    scales: { x: { time: false, distr: 4, asinh: 0.02 } }, series,
    axes: [{ label: 'speed [rad/s]' }, { label: 'friction torque [N m]' }] }, data, $('fplot'));
  $('finfo').innerHTML = lawText('catalog', f.catalog) + (f.identified ? lawText('identified', f.identified)
    : "<div>not identified on this unit: the controller uses the catalog's law (<code>plugwork identify</code> fits one)</div>");
}

function fillUnits(robot) {
  const was = $('fserial').value;
  $('fserial').innerHTML = robot.joints.map((j) => `<option value="${j.serial}">${esc(j.name)} (serial ${j.serial})</option>`).join('');
  if (robot.joints.some((j) => String(j.serial) === was)) $('fserial').value = was;
  refresh();
}

const refresh = () => show().catch((e) => log(`friction: ${e.message}`, 'bad'));
$('fserial').addEventListener('change', refresh);
$('frictionpanel').addEventListener('toggle', refresh);
app.onRobot = fillUnits;
if (app.robot) fillUnits(app.robot);
app.frictionReady = true;
