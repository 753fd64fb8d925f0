// Session websocket (docs/protocol.md §5) with automatic reconnect and per-client cids.

const V = 1;
const BACKOFF_MS = [250, 500, 1000, 2000, 4000];
const UNAUTHORIZED = 4401; // the server's close code for a missing or wrong token (reason: what to do)

/**
 * Open /ws/{sid} and keep it open.
 * @param {string} sid
 * @param {{onMessage:(m:object)=>void, onState:(s:string, info?:object)=>void}} handlers
 * @param {string|null} token
 */
export function createSocket(sid, { onMessage, onState }, token = null) {
  const prefix = Math.random().toString(36).slice(2, 7);
  let counter = 0;
  let ws = null;
  let attempt = 0;
  let closed = false;
  let timer = null;
  const pending = [];

  const url = () => {
    const base = location.origin.replace(/^http/, "ws");
    return `${base}/ws/${sid}${token ? `?token=${encodeURIComponent(token)}` : ""}`;
  };

  function connect() {
    if (closed) return;
    onState(attempt ? "reconnecting" : "connecting", { attempt });
    ws = new WebSocket(url());
    ws.onopen = () => {
      attempt = 0;
      onState("open");
      while (pending.length) ws.send(pending.shift());
    };
    ws.onmessage = (ev) => {
      let msg;
      try {
        msg = JSON.parse(ev.data);
      } catch {
        onMessage({ type: "error", code: "invalid_json", message: "the server sent a message that is not JSON" });
        return;
      }
      onMessage(msg);
    };
    ws.onclose = (ev) => {
      ws = null;
      if (closed) return;
      if (ev.code === UNAUTHORIZED) {
        onState("unauthorized", { reason: ev.reason || "this link's token is not accepted" });
        return; // reconnecting with the same token cannot help
      }
      if (ev.code === 1008) {
        onState("refused", { reason: ev.reason || "policy violation" });
        if (ev.reason === "not_found") return; // the session is gone: main.js creates a new one
      }
      const wait = BACKOFF_MS[Math.min(attempt, BACKOFF_MS.length - 1)];
      attempt += 1;
      onState("lost", { wait, attempt, code: ev.code });
      timer = setTimeout(connect, wait);
    };
    ws.onerror = () => {}; // onclose follows and reports
  }

  /** Send a client message; returns its cid. Queued while reconnecting (transport stays explicit). */
  function send(type, fields = {}) {
    const cid = `${prefix}-${++counter}`;
    const text = JSON.stringify({ v: V, type, cid, ...fields });
    if (ws && ws.readyState === WebSocket.OPEN) ws.send(text);
    else if (pending.length < 32) pending.push(text);
    return cid;
  }

  function close() {
    closed = true;
    clearTimeout(timer);
    if (ws) ws.close();
  }

  connect();
  return {
    send,
    close,
    isMine: (cid) => typeof cid === "string" && cid.startsWith(`${prefix}-`),
    get open() {
      return !!ws && ws.readyState === WebSocket.OPEN;
    },
  };
}
