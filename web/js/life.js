// The page's session lifecycle: which session the tab is joined to, its one socket, and the transitions
// join (boot, a preset, an import, a recovery) → reconnect (the socket's own, same join) → join another →
// suspend (pagehide) → resume (back from the back/forward cache). Each socket's handlers are bound to its
// join: once the tab has moved on, a late message or state change of the old socket is dropped, so an old
// session never writes into the new one's state, and at most one socket (with its reconnect timer) is alive.

/**
 * @param {{
 *   connect: (sid: string, handlers: {onMessage: (m: object) => void, onState: (s: string, info?: object) => void})
 *     => {send: (type: string, fields?: object) => string, close: () => void, isMine: (cid: unknown) => boolean},
 *   onMessage: (m: object) => void,
 *   onState: (s: string, info?: object) => void,
 *   remember: (sid: string) => void,
 *   detach: () => Promise<unknown>,
 *   leave: (sid: string) => void,
 * }} io `connect` opens a session's socket (socket.js); `remember` keeps the tab's session (sessionStorage, the
 *   address bar); `detach` lets the 3D view go of the old session, after which `leave` may drop it on the server
 */
export function createSessionLife(io) {
  let sid = null;
  let socket = null;
  let replay = null;
  let join = 0; // which join the live socket belongs to

  function open(id) {
    const mine = ++join;
    const bound = (fn) => (...args) => (mine === join ? fn(...args) : undefined);
    socket = io.connect(id, { onMessage: bound(io.onMessage), onState: bound(io.onState) });
  }

  function close() {
    join += 1; // whatever the old socket still delivers is dropped
    socket?.close();
    socket = null;
  }

  return {
    /** Join session `id` (`r`: the replay verdict of an imported run); the previous session is left. */
    join(id, r = null) {
      close();
      const old = sid;
      if (old && old !== id) io.detach().then(() => io.leave(old));
      sid = id;
      replay = r;
      io.remember(id);
      open(id);
    },
    /** Close the socket and keep the session (pagehide: a page with an open socket is not cached). */
    suspend: close,
    /** Open the session's socket again after `suspend` (a no-op while one is open or before any join). */
    resume() {
      if (sid && !socket) open(sid);
    },
    send: (type, fields) => (socket ? socket.send(type, fields) : null),
    isMine: (cid) => !!socket?.isMine(cid),
    get sid() {
      return sid;
    },
    get replay() {
      return replay;
    },
    set replay(r) {
      replay = r;
    },
    get connected() {
      return socket !== null;
    },
  };
}
