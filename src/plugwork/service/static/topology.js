// plugwork web app, the two trees: χ (the slaves in ring order, each edge its parent's port)
// and φ (the bodies, each actuated joint marked), drawn as SVG built node by node.
import { $, el, svgEl } from '/static/ui.js';

export const COLOURS = { base: '#6c757d', joint: '#2a5db0', link: '#e0a100', hub: '#1f9a8a', end_effector: '#b02a6a' };

function layoutTree(nodes, parentOf) {
  // depth-first: y by depth, x by leaf order; returns {id: [x, y]}
  const kids = {};
  for (const n of nodes) { const p = parentOf(n); (kids[p] ||= []).push(n); }
  const pos = {};
  let leaf = 0;
  const walk = (n, depth) => {
    const ch = kids[n.id] || [];
    if (!ch.length) { pos[n.id] = [leaf++, depth]; return; }
    ch.forEach((c) => walk(c, depth + 1));
    const xs = ch.map((c) => pos[c.id][0]);
    pos[n.id] = [(Math.min(...xs) + Math.max(...xs)) / 2, depth];
  };
  (kids[null] || []).forEach((r) => walk(r, 0));
  return { pos, width: Math.max(leaf, 1), depth: Math.max(...Object.values(pos).map((p) => p[1]), 0) + 1 };
}

// nodes: {id, lines: [bold, small], colour, tip, edge}
function drawTree(svg, nodes, parentOf) {
  const { pos, width, depth } = layoutTree(nodes, parentOf);
  const W = svg.clientWidth || 310, dy = Math.max(34, Math.min(46, 620 / depth)), dx = W / (width + 0.5);
  const bw = Math.min(96, dx * 0.95);
  svg.setAttribute('viewBox', `0 0 ${W} ${depth * dy + 22}`);
  svg.style.height = `${depth * dy + 22}px`;
  const xy = (id) => [(pos[id][0] + 0.75) * dx, pos[id][1] * dy + 16];
  const parts = [];
  for (const n of nodes) {
    const p = parentOf(n);
    if (p === null || !(p in pos)) continue;
    const [x1, y1] = xy(p), [x2, y2] = xy(n.id);
    parts.push(svgEl('line', { x1, y1, x2, y2, stroke: '#9aa3b5' }));
    if (n.edge) parts.push(svgEl('text', { class: 'edge', x: (x1 + x2) / 2 + 3, y: (y1 + y2) / 2 + 3, fill: '#445' }, n.edge));
  }
  for (const n of nodes) {
    const [x, y] = xy(n.id);
    parts.push(svgEl('g', { class: 'node', 'data-id': n.id }, svgEl('title', {}, n.tip),
      svgEl('rect', { x: x - bw / 2, y: y - 12, width: bw, height: 24, rx: 4, fill: n.colour }),
      svgEl('text', { x, y: y - 1.5, fill: '#fff', 'text-anchor': 'middle', 'font-weight': 600 }, n.lines[0]),
      svgEl('text', { x, y: y + 8.5, fill: '#eef', 'text-anchor': 'middle', class: 'small' }, n.lines[1])));
  }
  svg.replaceChildren(...parts);
}

export function drawTopology(r) {
  const moduleOfPos = {}, typeOfModule = {};
  for (const m of r.modules) { m.positions.forEach((p) => { moduleOfPos[p] = m; }); typeOfModule[m.label] = m.type; }
  const chi = r.network.map((s) => {
    const m = moduleOfPos[s.position];
    const ports = s.open_ports.join(', ');
    return {
      id: s.position, colour: COLOURS[m && m.type] || '#444',
      lines: [m ? m.module : s.module, `#${s.position} · s${s.serial}`],
      edge: s.parent_port === null ? '' : `port ${s.parent_port}`,
      tip: `slave #${s.position}: module ${m ? `${m.module} (${m.type}), named ${m.label}` : s.module}, serial ${s.serial}, `
        + `product code 0x${s.product_code.toString(16).padStart(8, '0')}; open ports ${ports}; `
        + (s.parent === 0 ? 'first on the ring (after the master)' : `on slave #${s.parent}, port ${s.parent_port}`),
      parent: s.parent === 0 ? null : s.parent,
    };
  });
  drawTree($('chi'), chi, (n) => n.parent);
  const parentBody = {}, edgeOf = {};
  for (const e of r.edges) { parentBody[e.child] = e.parent; edgeOf[e.child] = e; }
  const phi = r.bodies.map((b) => {
    const e = edgeOf[b.name];
    return {
      id: b.name, colour: COLOURS[typeOfModule[b.module]] || '#444',
      lines: [b.name.replace('_proximal', ' ·p').replace('_distal', ' ·d'), `${b.mass.toFixed(2)} kg`],
      edge: e && e.kind !== 'fixed' ? `⟳ ${e.name}` : '',
      tip: `body ${b.name} of module ${b.module}, ${b.mass.toFixed(3)} kg` + (e ? `; ${e.kind} joint ${e.name} from ${e.parent}` : ''),
    };
  });
  drawTree($('phi'), phi, (b) => parentBody[b.id] ?? null);
  // colours set on the elements: the page's policy allows no inline style attribute
  const swatches = Object.entries(COLOURS).map(([k, c]) => {
    const swatch = el('i');
    swatch.style.background = c;
    return el('span', {}, swatch, k.replace('_', ' '));
  });
  $('legend').replaceChildren(...swatches, el('span', { class: 'small' }, 'a node: module name, ring position #, serial s; hover for more'));
}
