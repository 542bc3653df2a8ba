// The viewer's session with handcast-server over WebSocket (PROTOCOL.md sections 1, 6, 8): HELLO,
// the clock offset from PING/PONG, and reconnecting by itself after the connection drops (a
// server restart): the owner resubscribes when the new session's STREAM_LIST arrives. Given
// several addresses (edge nodes of a cluster: `?ws=ws://a/ws,ws://b/ws`), a dropped connection
// moves on to the next one at once, and backs off only after trying them all.
//
// Messages are decoded with the protocol's JavaScript codec; handlers get the codec's message
// objects. Nothing here knows about frames or geometry. HELLO announces capability frame_ack
// (the owner acknowledges every FRAME: PROTOCOL.md section 7, flow control) and status (STATUS
// messages, among them the server's level-of-detail changes) and, unless the owner asks for
// Draco updates only (`updates: 'draco'`, the page's ?updates=draco), meshopt_updates (issue
// 11: per-frame updates coded with meshoptimizer, PROTOCOL.md section 5); `canAck`,
// `canAutoLod` and `canMeshopt` say what the server granted.
import {
  Capability, ErrorCode, Role, WEBSOCKET_PATH, WEBSOCKET_SUBPROTOCOL, clockSample, decodeMessage,
  encodeMessage, nowUs,
} from '../../../protocol/js/handcast-protocol.mjs';

const PING_INTERVAL_MS = 1000;
const CLOCK_SAMPLES = 8;           // PROTOCOL.md section 8: the smallest rtt of the last few
const RECONNECT_MIN_MS = 250;
const RECONNECT_MAX_MS = 4000;
const BASE_CAPABILITIES = Capability.delta_frames | Capability.stretch | Capability.normals |
  Capability.status | Capability.frame_ack | Capability.root_frames | Capability.sparse_acks;

export class Connection {
  /**
   * handlers: onMessage(message, {bytes, arrivedMs}), onState(state, detail), onError(entry),
   * onWelcome(welcome). bytes is the WebSocket message's length, arrivedMs performance.now()
   * when it arrived (before decoding: a FRAME_ACK's decode_us starts there).
   * state is one of 'connecting', 'open' (WELCOME received), 'closed' (a reconnect is scheduled),
   * 'refused' (not_authenticated: waits for a new token instead of retrying).
   * updates: 'meshopt' (the default: HELLO asks for meshopt_updates) or 'draco' (it does not).
   */
  constructor({ url, token = '', clientName = 'handcast-web 0.1', updates = 'meshopt', handlers }) {
    this.urls = (Array.isArray(url) ? url : String(url).split(',')).map((u) => u.trim()).filter(Boolean);
    this.urlIndex = 0;
    this.url = this.urls[0];
    this.token = token;
    this.clientName = clientName;
    this.handlers = handlers;
    this.capabilities = BASE_CAPABILITIES | (updates === 'draco' ? 0 : Capability.meshopt_updates);
    this.ws = null;
    this.state = 'idle';
    this.welcome = null;
    this.clockSamples = [];
    this.offsetUs = 0;     // server clock − ours
    this.rttUs = null;
    this.reconnects = 0;
    this.retryMs = RECONNECT_MIN_MS;
    this.pingTimer = null;
    this.retryTimer = null;
    this.refusedCode = 0;
    // Publisher and controller need the server's token when it has one, and a HELLO asking for
    // a role it cannot grant is refused whole: without a token, ask for every role first (a
    // server without a token grants them) and fall back to viewer alone.
    this.viewerOnly = false;
  }

  start() { this.connect(); }

  setToken(token) {
    this.token = token;
    this.viewerOnly = false;
    // A new token is only read in HELLO: start a new session with it.
    if (this.ws) this.ws.close(1000, 'new token');
    else this.connect();
  }

  get open() { return this.state === 'open'; }
  /** FRAME_ACK is granted: HELLO asked for capability frame_ack and WELCOME has it. */
  get canAck() { return !!this.welcome && (this.welcome.capabilities & this.capabilities & Capability.frame_ack) !== 0; }
  /** Sparse acks granted: only the FRAMEs with flag ack need a FRAME_ACK (with its frames count). */
  get sparseAcks() { return this.canAck && (this.welcome.capabilities & Capability.sparse_acks) !== 0; }
  /** SUBSCRIBE may ask for auto_lod: the server has capability auto_lod and granted frame_ack. */
  get canAutoLod() { return this.canAck && (this.welcome.capabilities & Capability.auto_lod) !== 0; }
  /** Meshopt updates granted: HELLO asked for them and WELCOME has the bit (edge nodes do not). */
  get canMeshopt() { return !!this.welcome && (this.welcome.capabilities & this.capabilities & Capability.meshopt_updates) !== 0; }

  send(message) {
    if (!this.ws || this.ws.readyState !== WebSocket.OPEN) return false;
    this.ws.send(encodeMessage(message));
    return true;
  }

  connect() {
    clearTimeout(this.retryTimer);
    this.retryTimer = null;
    this.setState('connecting', this.url);
    let ws;
    try {
      ws = new WebSocket(this.url, WEBSOCKET_SUBPROTOCOL);
    } catch (e) {
      this.scheduleReconnect(String(e));
      return;
    }
    ws.binaryType = 'arraybuffer';
    this.ws = ws;
    this.refusedCode = 0;
    ws.onopen = () => {
      ws.send(encodeMessage({
        type: 'HELLO', protocol_version: 1,
        roles: this.viewerOnly ? Role.viewer : Role.viewer | Role.controller | Role.publisher,
        capabilities: this.capabilities,
        token: this.token, client_name: this.clientName,
      }));
    };
    ws.onmessage = (event) => this.received(event.data);
    ws.onclose = (event) => {
      if (this.ws !== ws) return;
      this.ws = null;
      clearInterval(this.pingTimer);
      this.pingTimer = null;
      this.welcome = null;
      if (this.refusedCode === ErrorCode.not_authenticated && !this.viewerOnly && !this.token) {
        this.viewerOnly = true;
        this.connect();
        return;
      }
      if (this.refusedCode === ErrorCode.not_authenticated) {
        this.setState('refused', this.token ? 'the server refused the token: enter another on the left'
          : 'the server needs a token to view: enter it on the left');
        return;
      }
      this.scheduleReconnect(event.reason || `closed (${event.code})`);
    };
  }

  scheduleReconnect(why) {
    let wait = this.retryMs;
    if (this.urls.length > 1) {
      // The next address; the wait grows only once every address has been tried.
      this.urlIndex = (this.urlIndex + 1) % this.urls.length;
      this.url = this.urls[this.urlIndex];
      if (this.urlIndex !== 0) wait = RECONNECT_MIN_MS / 5;
      else this.retryMs = Math.min(RECONNECT_MAX_MS, this.retryMs * 2);
      why = `${why}; next: ${this.url}`;
    } else {
      this.retryMs = Math.min(RECONNECT_MAX_MS, this.retryMs * 2);
    }
    this.setState('closed', `${why}; reconnecting in ${(wait / 1000).toFixed(1)} s`);
    this.retryTimer = setTimeout(() => { this.reconnects++; this.connect(); }, wait);
  }

  setState(state, detail = '') {
    this.state = state;
    this.handlers.onState?.(state, detail);
  }

  received(data) {
    const arrivedMs = performance.now();
    let m;
    try {
      m = decodeMessage(data);
    } catch (e) {
      this.handlers.onError?.({ source: 'client', code: e.code ?? 0, codeName: e.codeName ?? 'decode', text: e.message });
      return;
    }
    switch (m.type) {
      case 'WELCOME':
        this.welcome = m;
        this.retryMs = RECONNECT_MIN_MS;
        this.clockSamples.length = 0;
        this.rttUs = null;
        this.offsetUs = Number(BigInt(m.server_time_us) - nowUs());  // first estimate; pings refine it
        this.setState('open', `session ${m.session_id.toString(16)}`);
        this.handlers.onWelcome?.(m);
        this.ping();
        this.pingTimer = setInterval(() => this.ping(), PING_INTERVAL_MS);
        return;
      case 'PING':
        this.send({ type: 'PONG', ping_send_us: m.send_us, receive_us: nowUs(), send_us: nowUs() });
        return;
      case 'PONG':
        this.pong(m);
        return;
      case 'ERROR':
        if (m.closing) this.refusedCode = m.code;
        break;
      default:
        break;
    }
    this.handlers.onMessage?.(m, { bytes: data.byteLength, arrivedMs });
  }

  ping() { this.send({ type: 'PING', send_us: nowUs() }); }

  pong(m) {
    const s = clockSample(m, nowUs());
    if (s.rtt_us < 0) return;
    this.clockSamples.push(s);
    if (this.clockSamples.length > CLOCK_SAMPLES) this.clockSamples.shift();
    let best = this.clockSamples[0];
    for (const c of this.clockSamples) if (c.rtt_us < best.rtt_us) best = c;
    this.offsetUs = best.offset_us;
    this.rttUs = best.rtt_us;
  }
}

/** The server's WebSocket URL for a page it served. */
export function defaultUrl(location) {
  return `${location.protocol === 'https:' ? 'wss:' : 'ws:'}//${location.host}${WEBSOCKET_PATH}`;
}
