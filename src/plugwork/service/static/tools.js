// plugwork web app, the picked chain's tool: open, close, or a width, and what its drive reports.
import { $, api, app, control, setText, tip } from '/static/ui.js';

const chain = () => app.robot && app.robot.chains.find((c) => c.tip === tip());

function rule() {  // a tool acts in any mode but a fault
  const m = app.state && app.state.mode;
  if (!m) return 'not connected to the robot';
  if (m === 'offline') return 'the server is gone: wait until the page is live again';
  if (m === 'fault') return 'the robot is in fault: press Hold first';
  const c = chain();
  return c && c.tool_command ? '' : `the tool on ${tip()} does not act`;
}

let shownFor = null;  // the chain whose tool the panel is laid out for

export function showTool(s) {  // the panel follows the picked chain; its readout, each state
  const c = chain();
  if (shownFor !== c) {
    shownFor = c;
    $('toolpanel').hidden = !(c && c.tool_command);
    if (c && c.tool_command) {
      $('twidthrow').hidden = c.tool_command !== 'width';
      $('twidth').max = (1000 * c.tool_stroke).toFixed(1);
    }
  }
  if (!c || !c.tool_command) return;
  const r = s && s.tools && s.tools[c.tip];
  setText($('tstate'), !r ? 'its drive reports nothing' : `${c.tool} at ${(1000 * r.width).toFixed(1)} mm`
    + (r.moving ? `, moving to ${(1000 * r.command).toFixed(1)} mm` : r.holding ? ', holding something' : ''));
}

const send = (command) => api('POST', '/tool', { frame: tip(), command });
control('btn-open', 'open', () => send('open'), rule);
control('btn-close', 'close', () => send('close'), rule);
control('btn-width', 'width', () => send(+$('twidth').value / 1000), rule);
