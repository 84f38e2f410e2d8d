// plugwork web app, drawing: a drawing previewed on the picked chain's sheet with the
// robot's verdict, run, and followed on the sheet and as an error over time.
import { $, act, api, app, applyRules, control, fillSelect, needsRunning, RULES, say, tip } from '/static/ui.js';
import { drawOverlay } from '/static/scene.js';

let errPlot = null;
export function clearPlots() {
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

export async function pollDrawing() {
  if (!app.drawing) return;
  const p = await api('GET', `/drawing/${app.drawing.id}`);
  app.lastProgress = p;
  plotDrawing(p);
}
setInterval(() => { if (app.state && app.state.mode === 'drawing') act('progress', pollDrawing); }, 250);

// a verdict holds for one robot, one sheet and one drawing: anything else clears it
export function forgetDrawing(why) {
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
  const frame = tip();
  return file ? file.text().then((svg) => ({ svg, size_mm: size, frame })) : Promise.resolve({ shape: $('shape').value, size_mm: size, frame });
}

async function preview() {
  const body = await drawingRequest();
  const epoch = app.epoch;
  const d = await act('preview', () => api('POST', '/drawing', body), $('btn-preview'));
  if (!d || epoch !== app.epoch) return;
  app.drawing = d;
  app.verdict = { reachable: d.reachable, reason: d.reason, version: app.robot.model_version };
  app.trace = [];
  $('verdict').textContent = d.reachable ? `reachable by the ${app.robot.dof}-DOF robot with ${d.frame}: ${d.duration_s.toFixed(1)} s of drawing`
    : `not reachable by the ${app.robot.dof}-DOF robot with ${d.frame}: ${d.reason}`;
  $('verdict').className = d.reachable ? 'ok' : 'bad';
  drawOverlay();
  clearPlots();
  plotDrawing({ reference: d.preview.flatMap((s) => [...s, [null, null]]), actual: [], progress: 0, max_xy_error_mm: null });
  applyRules();
}

export async function reevaluate(why) {  // after a change of the robot: the same drawing, checked again
  const had = app.drawing;
  forgetDrawing(`${why}: preview the drawing again`);
  if (had && app.sheet) {
    $('verdict').textContent = `${why}: checking the drawing again…`;
    await preview();
  }
}


RULES['btn-preview'] = () => (app.sheet ? '' : `teach a sheet for ${tip()} first: record three points, then Make sheet`);
$('btn-preview').addEventListener('click', () => { const why = RULES['btn-preview'](); if (why) say($('btn-preview'), why); else preview(); });
control('btn-draw', 'draw', async () => { app.trace = []; clearPlots(); return api('POST', `/drawing/${app.drawing.id}/run`); }, () => {
  if (!app.verdict) return 'preview the drawing first';
  if (!app.verdict.reachable) return `the robot cannot draw it: ${app.verdict.reason}`;
  return needsRunning();
});
for (const id of ['shape', 'size', 'svgfile']) $(id).addEventListener('change', () => forgetDrawing('a new drawing: preview it'));
fillSelect($('shape'), ['star', 'square', 'circle', 'house', 'star_in_circle'].map((s) => [s, s]));
