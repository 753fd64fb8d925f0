// Connection status: the pill in the top bar, a message while the socket is lost (it reconnects by
// itself, see socket.js), and a new session when the server no longer knows ours.

import { notify, clearKey } from "./toast.js";

/**
 * @param {HTMLElement} pill
 * @param {{opened:()=>void, stillThere:()=>Promise<boolean>, gone:()=>void}} io
 * @returns {(state:string, info?:object)=>void} the socket's onState handler
 */
export function createConnectionStatus(pill, io) {
  const set = (text, level) => {
    pill.textContent = text;
    pill.dataset.level = level;
  };
  const gone = () => {
    notify("warn", "The server no longer knows this session (it restarted or the session expired); starting a new one.", { key: "conn" });
    io.gone();
  };
  return (state, info = {}) => {
    if (state === "open") {
      set("online", "ok");
      clearKey("conn");
      io.opened();
    } else if (state === "lost") {
      set("reconnecting…", "bad");
      notify("warn", `Connection to the server lost; reconnecting automatically (attempt ${info.attempt})…`, { key: "conn", timeout: 0 });
      if (info.attempt >= 2) io.stillThere().then((yes) => yes || gone());
    } else if (state === "refused") {
      set("refused", "bad");
      if (info.reason === "not_found") gone();
    } else set(state, "warn");
  };
}
