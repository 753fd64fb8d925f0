// How the charts are viewed: the error charts' log axis, autoscale leaving the start transient out, the
// "reset zoom" button, presenter mode (no side panel, one chart filling the page, key p, Esc leaves) and
// the dark theme following the system setting (charts are rebuilt in the new colours).

const $ = (id) => document.getElementById(id);

/**
 * @param {{rebuild:(name?:string)=>void, resize:()=>void, resetZoom:()=>void, tMin:()=>number}} io
 *   rebuild(name): rebuild one chart pane (all when name is missing); tMin(): start of the metrics window
 */
export function createViewTools(io) {
  const log = $("log-errors");
  const skip = $("skip-transient");
  const unzoom = $("btn-unzoom");
  const presenter = $("btn-presenter");

  log.addEventListener("change", () => io.rebuild("errors"));
  skip.addEventListener("change", () => io.rebuild());
  unzoom.addEventListener("click", () => io.resetZoom());

  let regrid = false; // presenter mode shows one chart: the "all charts" grid comes back on leaving
  function setPresenter(on) {
    const grid = $("charts").classList.contains("grid");
    if (on && grid) $("btn-grid").click();
    if (!on && regrid && !grid) $("btn-grid").click();
    regrid = on && (grid || regrid);
    document.body.classList.toggle("presenter", on);
    presenter.setAttribute("aria-pressed", String(on));
    presenter.textContent = on ? "exit presenter" : "presenter";
    presenter.title = on ? "Back to the full dashboard (Esc)" : "Presenter mode: hide the side panel and let the chart fill the page (p)";
    requestAnimationFrame(io.resize);
  }
  presenter.addEventListener("click", () => setPresenter(!document.body.classList.contains("presenter")));
  document.addEventListener("keydown", (e) => {
    const tag = e.target?.tagName;
    if (e.defaultPrevented || e.ctrlKey || e.metaKey || e.altKey || ["INPUT", "SELECT", "TEXTAREA"].includes(tag) || e.target?.isContentEditable) return;
    if (e.key === "p" || e.key === "P") setPresenter(!document.body.classList.contains("presenter"));
    else if (e.key === "Escape" && document.body.classList.contains("presenter")) setPresenter(false);
  });

  const dark = window.matchMedia?.("(prefers-color-scheme: dark)");
  dark?.addEventListener("change", () => io.rebuild());

  return {
    logErrors: () => log.checked,
    yFrom: () => (skip.checked ? io.tMin() : NaN),
    onZoom: (zoomed) => {
      unzoom.disabled = !zoomed; // disabled, not hidden: the chart bar keeps its layout and the charts stay put
      document.body.dataset.zoomed = zoomed ? "1" : "";
    },
  };
}
