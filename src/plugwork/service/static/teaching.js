// plugwork web app, teaching: the points a hand records with the picked chain's tip, and the
// sheet they make. Each chain has its own (a robot with two arms, a sheet for each).
import { $, api, app, applyRules, control, el, mm, tip, withTip } from '/static/ui.js';
import { drawOverlay, drawSuggested } from '/static/scene.js';

export const nPoints = () => (app.teach ? app.teach.points.length : 0);

// Every chain's points and sheet; the picked chain's shown. Answers whether its sheet changed.
export async function loadTeach() {
  const chains = app.robot ? app.robot.chains.map((c) => c.tip) : [];
  const answers = await Promise.all(chains.map((frame) => api('GET', `/teach?frame=${encodeURIComponent(frame)}`)));
  app.taught = Object.fromEntries(answers.map((t) => [t.frame, t]));
  const t = app.taught[tip()] || { points: [], sheet: null, suggested: [] };
  app.teach = t;
  const version = app.robot ? app.robot.model_version : null;
  $('points').replaceChildren(...t.points.map((p) => el('li', {}, `${mm(p.position)} `,
    el('small', {}, p.model_version === version ? '' : `taught with the ${p.dof}-DOF robot (v${p.model_version})`))));
  const changed = JSON.stringify(t.sheet) !== JSON.stringify(app.sheet);
  app.sheet = t.sheet;
  if (answers.length) drawSuggested(answers[0].suggested);
  $('teachtitle').textContent = `with ${tip()}`;
  $('sheetinfo').textContent = t.sheet ? `sheet of ${tip()}: ${(1000 * t.sheet.width).toFixed(0)} × ${(1000 * t.sheet.height).toFixed(0)} mm at ${mm(t.sheet.origin)}`
    + (t.sheet.taught_with ? `, taught with the ${t.sheet.taught_with.dof}-DOF robot (v${t.sheet.taught_with.model_version})` : '') : `no sheet for ${tip()} yet`;
  drawOverlay();
  applyRules();
  return changed;
}

control('btn-record', 'record', () => api('POST', withTip('/teach/record')),
  () => (app.state && app.state.mode === 'teaching' ? '' : 'press Teach first, then drag the orange ball to a corner of the sheet'));
control('btn-undo', 'undo', () => api('DELETE', withTip('/teach/last')), () => (nPoints() ? '' : 'no point recorded yet'));
control('btn-clear', 'clear', () => api('DELETE', withTip('/teach')), () => (nPoints() ? '' : 'no point recorded yet'));
control('btn-sheet', 'sheet', () => api('POST', withTip('/teach/sheet')),
  () => (nPoints() >= 3 ? '' : `a sheet needs three recorded points (origin, +x, +y): ${nPoints()} recorded`));
