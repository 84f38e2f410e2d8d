// plugwork web app, the guided experiment: the paper's steps, the current one marked, and
// the control to use next outlined.
import { $, app, el, setText } from '/static/ui.js';
import { nPoints } from '/static/teaching.js';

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

let outlined = null, shownSteps = '';
export function guideSteps() {
  if (!app.state || !app.robot) return;
  const steps = stepsNow();
  const current = steps.findIndex(([, done]) => !done);
  const now = steps.map(([name, done], i) => `${name}:${done ? 'done' : i === current ? 'now' : ''}`).join();
  if (now !== shownSteps) {  // built again only when a step changed, not with every state
    shownSteps = now;
    $('steps').replaceChildren(...steps.map(([name, done], i) => el('li', { class: done ? 'done' : i === current ? 'now' : '' }, name)));
  }
  const [target, hint] = current < 0 ? [null, 'the experiment is done: build another robot, or draw again'] : steps[current][2];
  setText($('stephint'), hint);
  app.step = current < 0 ? 'done' : `${current + 1}:${steps[current][0]}`;
  if (outlined && outlined.id !== target) outlined.classList.remove('next');
  outlined = target ? $(target) : null;
  if (outlined) outlined.classList.add('next');
}

