// uPlot as every chart module imports it: uPlot itself, with every live chart remembered so that any chart on the
// page can be exported (ui/export.js reads its canvas, data and scales). Statics (sync, paths…) are uPlot's.

import uPlot from "/vendor/uplot/uPlot.esm.js";

const live = new Set();

export default function Tracked(opts, data, target) {
  const u = new uPlot(opts, data, target);
  live.add(u);
  const legend = u.root.querySelector(".u-legend"); // it scrolls with many lanes: reachable by keyboard
  if (legend) Object.assign(legend, { tabIndex: 0, title: "Legend (scrolls with many lanes)" });
  const destroy = u.destroy;
  u.destroy = () => {
    live.delete(u);
    destroy();
  };
  return u;
}
Object.assign(Tracked, uPlot);

/** The live charts drawn inside `el`, in page order. */
export function chartsIn(el) {
  return [...live].filter((u) => el.contains(u.root))
    .sort((a, b) => (a.root.compareDocumentPosition(b.root) & Node.DOCUMENT_POSITION_FOLLOWING ? -1 : 1));
}
