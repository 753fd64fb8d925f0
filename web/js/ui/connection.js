// What the user is told about the server: the connection pill, a message while the socket is lost (it
// reconnects by itself, see socket.js), a new session when the server no longer knows ours, and the
// feedback for every event and error message (log, parameter cell, toast; never a silent failure).

import { notify, clearKey, errorText } from "./toast.js";

const LANE_LOOK = ["controller", "preview", "name", "colour"];

/**
 * @param {{log:object, laneName:(j:number)=>string, queueUi:()=>void, refreshSession:()=>void, params:()=>object,
 *          diverged:()=>boolean}} io  diverged: whether a lane is diverged now
 */
export function createMessageFeedback(io) {
  function onEvent(m) {
    io.log.add(m);
    const params = io.params();
    if (m.cid) params?.answer(m.cid, null);
    if (m.kind === "set") params?.refresh();
    if ((m.kind === "set" && LANE_LOOK.includes(m.path)) || (m.kind === "lane" && !m.resets)) io.refreshSession();
    const name = io.laneName(m.lane);
    const who = (r) => (r && r.includes(name) ? r : `${name}: ${r}`);
    // One short toast, counted; the full reason is on the lane's stability row (Params tab) and the Lanes tab.
    if (m.kind === "status" && m.status === "diverged") notify("error", `${name} diverged: change the gain, then restart the lane or reset the run (why: Params or Lanes tab)`, { key: "diverged", timeout: 0 });
    if (m.kind === "status" && m.status === "rule capacity reached") notify("warn", who(m.reason || "rule capacity reached"), { key: `cap-${m.lane}` });
    if (m.kind === "restart" && !io.diverged()) clearKey("diverged"); // the advice is followed: no lane is down
    if (m.kind === "status" || m.kind === "transport" || m.kind === "set" || m.kind === "restart") io.queueUi();
  }
  function onError(m) {
    io.log.add({ ...m, kind: "error" });
    const mine = m.cid && io.params()?.answer(m.cid, m);
    notify("error", errorText(m), { allowed: m.allowed, key: mine ? `err-${m.field}` : undefined });
  }
  return { onEvent, onError };
}

/**
 * @param {HTMLElement} pill
 * @param {{opened:()=>void, lost:()=>void, stillThere:()=>Promise<boolean>, gone:()=>void}} io  lost: the
 *   socket dropped (the page stops claiming the run is running)
 * @returns {(state:string, info?:object)=>void} the socket's onState handler
 */
export function createConnectionStatus(pill, io) {
  const set = (text, level) => {
    pill.textContent = text;
    pill.dataset.level = level;
  };
  const gone = () => {
    clearKey("conn");
    io.gone();
  };
  return (state, info = {}) => {
    if (state === "open") {
      set("online", "ok");
      clearKey("conn");
      io.opened();
    } else if (state === "lost") {
      set("reconnecting…", "bad");
      io.lost();
      notify("warn", `Connection to the server lost; reconnecting automatically (attempt ${info.attempt})…`, { key: "conn", timeout: 0 });
      if (info.attempt >= 2) io.stillThere().then((yes) => yes || gone());
    } else if (state === "unauthorized") {
      set("no access", "bad");
      notify("error", info.reason, { key: "conn", timeout: 0 });
    } else if (state === "refused") {
      set("refused", "bad");
      if (info.reason === "not_found") gone();
    } else set(state, "warn");
  };
}
