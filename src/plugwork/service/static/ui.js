// plugwork web app, what every view shares: the app's state, the API, the log, and the
// controls that say why they are refused. Server text only ever goes into the page as text
// (textContent, option labels, attributes), never as markup.

export const $ = (id) => document.getElementById(id);
export const mm = (p) => `(${p.map((x) => (1000 * x).toFixed(1)).join(', ')}) mm`;

export const app = {
  robot: null, state: null, chain: null, taught: {}, teach: null, sheet: null, drawing: null, verdict: null, trace: [],
  dragging: false, rig: null, jointsEdited: false, history: { ran: false, drawings: [], reconfigured: [], sheets: [] }, drags: [],
};
window.plugwork = app;  // for the browser tests and the curious

// An element with properties (`class`, `data-*` and `aria-*` as attributes) and children (strings as text).
export function el(tag, props = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (v === undefined || v === null) continue;
    if (k === 'class' || k.startsWith('data-') || k.startsWith('aria-')) e.setAttribute(k, v); else e[k] = v;
  }
  e.append(...children.flat().filter((c) => c !== null && c !== undefined));
  return e;
}

// The same for SVG: every property an attribute.
export function svgEl(tag, attrs = {}, ...children) {
  const e = document.createElementNS('http://www.w3.org/2000/svg', tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  e.append(...children.flat().filter((c) => c !== null && c !== undefined));
  return e;
}

// Text into an element only when it changed: the state comes 50 times a second, and every
// write, even of the same text, makes the browser lay out and paint again.
export function setText(e, text) {
  if (e.textContent !== text) e.textContent = text;
}

// A select's options from [value, label] pairs; the chosen value kept when it is still there.
export function fillSelect(select, items) {
  const was = select.value;
  select.replaceChildren(...items.map(([value, text]) => el('option', { value: String(value) }, text)));
  if (items.some(([value]) => String(value) === was)) select.value = was;
}

// The chain tip the person picked (teaching, drawing, the hand, Cartesian targets act on it).
export const tip = () => app.chain || (app.robot && app.robot.chains.length ? app.robot.chains[0].tip : null);
export const withTip = (path) => `${path}${path.includes('?') ? '&' : '?'}frame=${encodeURIComponent(tip())}`;

export async function api(method, path, body) {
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

export function log(text, kind = '') {
  if (!$('log')) return;
  $('log').prepend(el('li', { class: kind || undefined }, text));
  while ($('log').children.length > 200) $('log').lastChild.remove();
}

// A message next to a control: why it was refused, or how a move it started ended.
export const whyOf = (id) => document.querySelector(`.why[data-for="${id}"]`);
export function say(control, text, kind = 'bad') {
  if (!control) return;
  let why = whyOf(control.id);
  if (!why) {
    why = el('div', { class: 'why', 'data-for': control.id });
    (control.closest('.row, .group') || control).insertAdjacentElement('afterend', why);
  }
  why.textContent = text;
  delete why.dataset.rule;
  why.className = 'why ' + kind;
  why.hidden = !text;
}

// Run a request for a control; a refusal is said at the control (and in the log).
export async function act(what, fn, control = null) {
  say(control, '');  // what it said last no longer holds (what `fn` says now stays)
  try {
    return await fn();
  } catch (e) {
    say(control, `${what} refused: ${e.message}`);
    log(`${what} refused: ${e.message}`, 'bad');
    return null;
  }
}

// ---------------------------------------------------------------- what each control needs
// A control the robot's state does not allow is greyed out; its tooltip says why and what to
// do first, and a click on it says the same next to it (no request is sent).
export const RULES = {};
export function needsRunning() {
  const m = app.state && app.state.mode;
  if (m === 'running') return '';
  if (m === 'teaching') return 'the robot is teaching (a hand moves it): press Run first';
  if (m === 'drawing') return 'a drawing is under way: wait for it to end, or press Run to stop it';
  if (m === 'identifying') return 'an identification is exciting the robot: wait for it to end, or press Run to stop it';
  if (m === 'fault') return 'the robot is in fault: press Hold, then Run';
  if (m === 'offline') return 'the server is gone: wait until the page is live again';
  return `the robot is ${m || 'not connected'}: press Run first`;
}

export function applyRules() {
  for (const [id, rule] of Object.entries(RULES)) {
    const b = $(id), why = rule();
    const said = whyOf(id);
    if (said && said.dataset.rule && said.textContent !== why) said.hidden = true;  // what a click on it said no longer holds
    if (b.title === why && b.hasAttribute('aria-disabled')) continue;  // as it was: nothing to lay out again
    b.classList.toggle('blocked', !!why);
    b.setAttribute('aria-disabled', why ? 'true' : 'false');
    b.title = why;
  }
}

// A button that runs `fn` when its rule (if any) allows, and says why not otherwise.
export function control(id, what, fn, rule = null) {
  if (rule) RULES[id] = rule;
  const b = $(id);
  b.addEventListener('click', () => {
    const why = RULES[id] && RULES[id]();
    if (why) { say(b, why, 'bad'); whyOf(id).dataset.rule = '1'; return; }
    act(what, fn, b);
  });
}
