// plugwork web app: topology, 3D robot, controls, teaching by hand, drawing, build panel, events.
// Talks only to the service's /api/v1 and its WebSocket stream. The token came in the page's
// URL once; the server keeps it in an HttpOnly cookie, so it leaves the address bar now.
// One module per view (ui.js holds what they share); this one loads the robot, follows the
// stream and hands each state and event to the views.
import { $, api, app, applyRules, fillSelect, log, say, setText, tip, whyOf } from '/static/ui.js';
import { loadModel, setView, showState } from '/static/scene.js';
import { drawTopology } from '/static/topology.js';
import { loadTeach } from '/static/teaching.js';
import { forgetDrawing, pollDrawing, reevaluate } from '/static/drawing.js';
import { fillGains, fillJoints, fillMounts, followJoints, loadBuild } from '/static/panels.js';
import { guideSteps } from '/static/guide.js';
import { showTool } from '/static/tools.js';

if (new URLSearchParams(location.search).has('token')) history.replaceState(null, '', location.pathname + location.hash);

// ---------------------------------------------------------------- the robot and its chains
async function loadRobot() {
  app.robot = await api('GET', '/robot');
  const chains = app.robot.chains.map((c) => `${c.name}: ${c.joints.length} joints${c.tool ? ', ' + c.tool : ''}`).join('; ');
  $('summary').textContent = `${app.robot.dof}-DOF robot, model v${app.robot.model_version}, ${app.robot.modules.length} modules (${chains})`;
  drawTopology(app.robot);
  fillMounts(app.robot);
  fillSelect($('chain'), app.robot.chains.map((c) => [c.tip, `${c.name} (${c.tip}${c.tool ? ', ' + c.tool : ''})`]));
  $('chainpick').hidden = app.robot.chains.length < 2;
  app.chain = $('chain').value || null;
  fillJoints();
  if (app.onRobot) app.onRobot(app.robot);
  await loadBuild();
}

// The person picks the chain that teaching, drawing, the hand and Cartesian targets act on.
$('chain').addEventListener('change', async () => {
  app.chain = $('chain').value;
  await loadTeach();
  forgetDrawing(`chain ${app.chain}: preview a drawing on its sheet`);
  if (app.state) onState(app.state);
});

function readout(s) {
  const at = s.tips[tip()];
  if (!at) return;
  setText($('tipname'), tip());
  setText($('tipxyz'), `x ${(1000 * at.position[0]).toFixed(1)}  y ${(1000 * at.position[1]).toFixed(1)}  z ${(1000 * at.position[2]).toFixed(1)} mm`);
  const zAxis = at.rotation.map((row) => row[2]);
  const tilt = Math.acos(Math.max(-1, Math.min(1, -zAxis[2]))) * 180 / Math.PI;
  setText($('tiptilt'), `tool axis ${tilt.toFixed(1)}° from straight down`);
}

function onState(s) {
  app.state = s;
  const badge = $('mode');
  setText(badge, s.mode);
  if (badge.className !== 'badge ' + s.mode) badge.className = 'badge ' + s.mode;
  setText($('reason'), s.reason || (s.controller.mode === 'fallback' ? s.controller.reason : ''));
  if ($('reason').title !== $('reason').textContent) $('reason').title = $('reason').textContent;
  if (app.robot && s.q.length === app.robot.joints.length) followJoints(s.q);
  showState(s);
  readout(s);
  showTool(s);
  if (!$('gains').children.length) fillGains(s.controller.stiffness, s.controller.damping_ratio);
  if (s.mode === 'running') app.history.ran = true;
  applyRules();
  guideSteps();
}

async function onEvent(e) {
  if (e.event === 'design') { if (app.onDesign) app.onDesign(e); if (!e.done) return; }
  if (e.event === 'identification') { if (app.onIdentification) app.onIdentification(e); if (!e.done) return; }
  log(`t = ${e.time.toFixed(3)} s  ${e.message}`, ['fault', 'refused', 'held'].includes(e.event) || e.arrived === false ? 'bad' : '');
  if (e.event === 'reconfigured') {  // what a person reads first; the 3D model last
    app.history.reconfigured.push(e);
    await loadRobot();
    await loadTeach();
    await reevaluate('the robot changed');
    await loadModel();
  }
  if (e.event === 'rig') await loadBuild();
  if ((e.event === 'recorded' || e.event === 'sheet') && (await loadTeach())) forgetDrawing('a new sheet: preview the drawing on it');
  if (e.event === 'sheet') app.history.sheets.push({ dof: e.taught_with && e.taught_with.dof, version: app.robot.model_version, frame: e.frame });
  if (e.event === 'arrived' && app.moveControl === $('btn-home')) app.homed = e.arrived;
  if (e.event === 'arrived' && app.moveControl) {
    const b = app.moveControl;
    say(b, e.message, e.arrived ? 'ok' : 'bad');
    setTimeout(() => { if (whyOf(b.id) && whyOf(b.id).textContent === e.message) say(b, ''); }, 15000);  // said, then out of the way
    app.moveControl = null;
  }
  if (e.event === 'drawing_done') {
    await pollDrawing();
    app.history.drawings.push({ dof: app.robot.dof, max: e.max_xy_error_mm, frame: app.drawing && app.drawing.frame });
    say($('btn-draw'), e.message, 'ok');
  }
  applyRules();
  guideSteps();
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

for (const v of ['3d', 'top', 'front']) $('view-' + v).onclick = () => setView(v);
app.setView = setView;

(async () => {
  setView('3d');
  await loadRobot();
  await loadModel();
  await loadTeach();
  forgetDrawing('choose a drawing and Preview: the verdict says whether this robot reaches it');
  connect();
  app.ready = true;
})();
