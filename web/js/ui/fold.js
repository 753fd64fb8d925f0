// Charts too small to read fold into presenter mode: where a plot of the chart tab shown would be under MIN_PLOT
// px high (125 % zoom on a 1366×768 screen), the chart area says so in one line with a button to presenter mode,
// instead of drawing plots a class cannot read. The "all charts" grid is an overview chosen by hand: it never folds.

export const MIN_PLOT = 120; // [CSS px] the least plot height a chart is drawn at

/**
 * @param {HTMLElement} area the chart area (#charts)
 * @param {HTMLElement} notice the fold's message (#chart-fold), inside the chart card
 * @param {{present:()=>void}} io present: enter presenter mode
 */
export function createFold(area, notice, io) {
  let folded = null; // the area's size when it folded: it unfolds once it is larger
  let queued = false;

  const plots = () => [...area.querySelectorAll(".u-over")].filter((e) => e.offsetParent !== null);
  function set(size) {
    folded = size;
    area.classList.toggle("folded", !!size);
    notice.hidden = !size;
    document.body.dataset.folded = size ? "1" : "";
  }
  let measured = ""; // the plot heights the latest check measured
  const resized = new ResizeObserver(() => schedule());
  let watched = []; // the plots observed
  /** The fold decided: body[data-fold-settled] is "1" until the next check is scheduled (the tests wait on it). */
  const settled = () => (document.body.dataset.foldSettled = "1");
  function check() {
    queued = false;
    const w = area.clientWidth;
    const h = area.clientHeight;
    if (folded && w <= folded.w && h <= folded.h) return settled();
    set(null);
    if (area.classList.contains("grid") || !w || !h) return settled();
    const shown = plots();
    // A plot resized later (a chart lays out a few frames after it is shown) is measured again. Observing calls
    // back once at once: only a new set of plots is observed, so that the first callback is the only extra check.
    if (shown.length !== watched.length || shown.some((e, k) => e !== watched[k])) {
      resized.disconnect();
      for (const e of shown) resized.observe(e);
      watched = shown;
    }
    // Decide on sizes that two checks agree on: a plot caught in the middle of its chart's layout neither folds
    // the area (which then unfolds only once it grows) nor keeps a plot that settles under MIN_PLOT drawn.
    const heights = shown.map((e) => Math.round(e.getBoundingClientRect().height));
    if (heights.join() !== measured) {
      measured = heights.join();
      return schedule();
    }
    if (Math.min(...heights) < MIN_PLOT) set({ w, h });
    settled();
  }
  /** Measure again after the charts have been resized (their ResizeObserver draws in the next frame). */
  function schedule(again = false) {
    if (again) {
      set(null); // another tab or view: its own plots are measured
      measured = "";
    }
    document.body.dataset.foldSettled = "";
    if (queued) return;
    queued = true;
    requestAnimationFrame(() => requestAnimationFrame(check));
  }
  new ResizeObserver(() => schedule()).observe(area);
  area.addEventListener("click", (e) => e.target.closest?.(".explain-views [data-view]") && schedule(true));
  notice.querySelector("button").onclick = io.present;
  return { schedule };
}
