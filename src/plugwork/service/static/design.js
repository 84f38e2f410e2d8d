// plugwork web app, design panel: a task in (a shipped one or edited YAML), ranked assemblies
// out, one of them built on the simulated rig, and the task's points visited by the new robot.
import * as THREE from 'three';
import { $, act, api, app, el, fillSelect, log } from '/static/ui.js';
import { redraw, scene } from '/static/scene.js';

const markers = new THREE.Group();  // the task's points in the 3D view
scene.add(markers);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function showTargets(targets) {
  markers.clear();
  const ball = new THREE.SphereGeometry(0.006, 10, 8);
  const paint = new THREE.MeshBasicMaterial({ color: '#d6336c' });
  for (const t of targets) {
    const m = new THREE.Mesh(ball, paint);
    m.position.set(...t.position);
    markers.add(m);
  }
  redraw();
}

function showResult(d) {
  app.design = d;
  const v = $('dverdict');
  const how = d.exhaustive ? 'whole space' : d.budget_hit ? 'budget spent' : 'beam';
  const asked = app.designAsked || d.proposals.length;
  const closest = d.rejected.length ? `; closest miss ${d.rejected[0].assembly}: ${d.rejected[0].reason}` : '';
  const fewer = d.proposals.length >= asked ? ''
    : d.exhaustive ? ` — only ${d.proposals.length} of the ${asked} asked: no other assembly in the whole space meets the task${closest}`
      : d.budget_hit ? ` — only ${d.proposals.length} of the ${asked} asked: the budget of ${d.evaluated} evaluations ran out (raise it for more)${closest}`
        : ` — only ${d.proposals.length} of the ${asked} asked: the beam search kept no other assembly that meets the task${closest}`;
  v.textContent = d.proposals.length
    ? `${d.proposals.length} proposal(s) by ${d.objective}; ${d.evaluated} evaluated, ${d.pruned} pruned (${how}), ${d.seconds.toFixed(1)} s${fewer}`
    : `no assembly meets the task${closest}`;
  v.className = d.proposals.length ? 'ok' : 'bad';
  const head = el('tr', {}, ...['#', 'modules', 'DOF', 'kg', 'worst τ', ''].map((h) => el('th', {}, h)));
  const rows = d.proposals.flatMap((p) => {
    const worst = Math.max(0, ...Object.values(p.worst_torque_ratio));
    const button = el('button', { 'data-rank': p.rank }, 'build');
    button.onclick = () => build(p.rank, button);
    return [el('tr', {}, ...[p.rank, p.modules, p.dof, p.mass_kg.toFixed(1), `${(100 * worst).toFixed(0)}%`].map((x) => el('td', {}, x)), el('td', {}, button)),
      el('tr', {}, el('td', { class: 'chain', colSpan: 6 }, p.assembly.split(' > ').slice(1).join(' › ')))];
  });
  $('dresults').replaceChildren(head, ...rows);
  showTargets(d.targets);
}

async function build(rank, button) {
  const r = await act('build', () => api('POST', `/design/${app.design.id}/build`, { rank }), button);
  if (!r) return;
  for (const tr of $('dresults').querySelectorAll('tr')) tr.classList.remove('built');
  button.closest('tr').classList.add('built');
  app.built = rank;
  $('btn-tour').disabled = false;
  log(`rig rebuilt as proposal ${rank} (${r.modules} modules): rediscovering`);
}

async function search() {
  $('btn-design').disabled = true;
  $('dprogress').value = 0;
  $('dverdict').textContent = 'searching…';
  $('dverdict').className = '';
  app.designAsked = +$('dtop').value;
  const d = await act('design', () => api('POST', '/design', { task_yaml: $('dyaml').value, top: app.designAsked, budget: +$('dbudget').value }), $('btn-design'));
  $('btn-design').disabled = false;
  if (!d) { $('dverdict').textContent = 'the task was refused: see the reason above'; $('dverdict').className = 'bad'; return; }
  $('dprogress').value = 1;
  showResult(d);
}

async function tour() {
  // the rebuilt robot visits every point of the task at the search's own solutions (a joint
  // move: a straight line between two points may leave the workspace of a small robot),
  // getting to the first along the way the search found free of collisions
  const d = app.design, p = d && d.proposals[app.built - 1];
  if (!p) return;
  await act('run', () => api('POST', '/mode', { mode: 'running' }));
  for (const q of [...(p.way_home || []).slice(1, -1), ...p.solutions]) {
    const move = await act('visit', () => api('POST', '/pose', { q }), $('btn-tour'));
    if (!move) return;
    await sleep(1000 * move.duration_s + 300);
  }
  log(`visited the task's ${d.targets.length} points`);
}

app.onDesign = (e) => {
  if (e.budget) $('dprogress').value = Math.min(1, e.evaluated / e.budget);
  if (!e.done && e.best) $('dverdict').textContent = `searching… ${e.evaluated} evaluated, best so far: ${e.best.split(' > ').length} modules`;
};

(async () => {
  const t = await api('GET', '/design/tasks');
  fillSelect($('dtask'), t.tasks.map((x) => [x.name, x.name]));
  const fill = () => { $('dyaml').value = t.tasks.find((x) => x.name === $('dtask').value).yaml; };
  $('dtask').onchange = fill;
  if (t.tasks.length) fill();
  $('btn-design').onclick = search;
  $('btn-tour').onclick = tour;
  app.designReady = true;
})();
