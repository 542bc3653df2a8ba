// The handcast browser viewer: the stream list, the selected hand (three.js, smooth normals,
// orbit camera, stretch map), level of detail, wrinkles on/off on every stream that offers it, the
// replay timeline (PLAYBACK_CONTROL / PLAYBACK_STATE), an overlay of live figures, and
// reconnection after a server restart. Its figures are on window.handcast for tests.
//
// Data flow: connection.js (session) → onFrame (one subscription; at most one decode in flight,
// the newest frame waiting) → frame-decode.js (DRACOLoader) → hand-mesh.js → the render loop,
// which measures latency when the frame is drawn.
//
// Flow control (PROTOCOL.md section 7): every FRAME of the subscribed stream that arrives is
// acknowledged with FRAME_ACK once the page is done with it. A decoded frame is acknowledged at
// once, with decode_us = its arrival → its mesh decoded; an ack of sequence N covers every frame
// up to N, so frames skipped for a newer one (newest wins) are covered by the newer one's ack,
// and whatever is left unacknowledged when nothing is waiting or decoding (a frame skipped for a
// keyframe with an older sequence, one that could not be decoded) is acknowledged then, with
// decode_us 0. The server keeps at most 2 frames unacknowledged per subscription, so one left
// out would stop the stream. A frame whose sequence is at or below one acknowledged already (a
// keyframe sent again: a joiner's, or a new level's, is the level's last interval keyframe, with
// its old sequence) is covered by that ack and not acknowledged again: such an ack changes
// nothing on the server, and its old sequence would only skew the server's count of frames
// delivered against frames produced, by which it chooses the level. With sparse acks (granted
// in WELCOME) the server asks for the acks it needs (FRAME flag ack: keyframes, and the frame
// that fills the window of a viewer far ahead of the stream); an ack is sent only when it covers
// such a frame, and says how many frames it covers (flag counted); the others wait in `waiting`.
//
// Level of detail: "auto" (the default; ?lod=auto) subscribes with auto_lod and lod 255, and the
// server chooses the level and changes it mid-subscription (each change starts with that level's
// keyframe; a STATUS says why); ?lod=N, or picking a level, fixes it.
//
// Wrinkles (PROTOCOL.md section 5, variants): a stream whose record offers the option
// no_wrinkles can be watched without them; the switch re-subscribes the same stream with that
// option (the next frame is that variant's keyframe). It is hidden where the stream does not
// offer it. ?wrinkles=off starts with them off.
//
// Per-frame updates (issue 11): the page asks for meshopt updates (capability meshopt_updates,
// PROTOCOL.md section 5) and decodes them in the page; ?updates=draco asks for the stream's
// Draco updates alone (for comparison, and as an edge node serves them anyway). The format in
// use, what was decoded by kind and each kind's decode time (decode start → vertex data, the
// Draco ones through the loader's worker) are on window.handcast.updates and in the overlay.
// ?keepFrames=N keeps copies of the last N frames' vertex data for tests
// (handcast.keptFrames(), handcast.keptFrame(sequence)).
import {
  AmbientLight, Color, DirectionalLight, HemisphereLight, PerspectiveCamera, Scene, Vector3,
  WebGLRenderer,
} from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { DRACOLoader } from 'three/addons/loaders/DRACOLoader.js';
import { FRAME_HEADER_BYTES, MessageType, Role, SubscribeOption, errorCodeName, nowUs, splitFramePayload } from '../../../protocol/js/handcast-protocol.mjs';
import { Connection, defaultUrl } from './connection.js';
import { decodeDelta, decodeKeyframe, isMeshoptUpdate } from './frame-decode.js';
import { HandMesh } from './hand-mesh.js';
import { setUpXrPublishing } from './xr-publish.js';

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const MAX_ERRORS_KEPT = 100;
const LATENCIES_KEPT = 512;
const LOD_HISTORY_KEPT = 20;
const AUTO_LOD_ANY = 255;     // SUBSCRIBE.lod with auto_lod: no upper limit
const FALLBACK_LOD = 1;       // "auto" on a server that cannot choose
const DECODE_TIMES_KEPT = 512;
const UPDATES = params.get('updates') === 'draco' ? 'draco' : 'meshopt';
const KEEP_FRAMES = Math.max(0, Math.min(256, Math.floor(Number(params.get('keepFrames'))) || 0));

/** ?lod=auto (or none) → 'auto'; ?lod=N → N. */
function parseLod(v) {
  if (v === null || v === '' || v === 'auto') return 'auto';
  const n = Number(v);
  return Number.isInteger(n) && n >= 0 ? n : 'auto';
}

// --- the figures tests read -----------------------------------------------------------------
const hc = {
  connection: 'idle',       // idle, connecting, open, closed, refused
  connectionDetail: '',
  serverUrl: '',            // the WebSocket address in use (one of ?ws=a,b,... when given several)
  reconnects: 0,
  sessions: 0,              // WELCOMEs received
  roles: 0,                 // granted in WELCOME
  serverCapabilities: 0,    // WELCOME.capabilities
  streams: [],              // stream records (PROTOCOL.md section 5), as the codec gives them
  selected: null,           // name of the selected stream
  subscribed: null,         // {stream_id, name, lod, stretch, options} while subscribed
  wrinkles: params.get('wrinkles') !== 'off',  // the switch; applies where the stream offers it
  framesReceived: 0,
  framesDecoded: 0,
  keyframesDecoded: 0,
  framesDisplayed: 0,
  decodeErrors: 0,
  droppedByServer: 0,       // sum of FRAME.dropped_since_last
  droppedByViewer: 0,       // frames replaced by a newer one before they were decoded
  lastLatencyMs: null,      // sample capture → drawn, server clock via the ping offset
  recentLatenciesMs: [],    // the last LATENCIES_KEPT of them, oldest first
  latencySamples: 0,        // every latency measured (so a reader knows how many are new)
  acksSent: 0,              // FRAME_ACKs sent
  clockOffsetMs: 0,
  rttMs: null,
  fps: 0,
  bytesPerFrame: 0,
  vertexCount: 0,
  keyframeExtentM: 0,       // the diagonal of the last keyframe's bounding box, metres
  frameExtentM: 0,          // the same for the last frame drawn (keyframe or update)
  // The level of detail: level, the one of the mesh on screen (null before the first keyframe);
  // auto, the server chooses it; reason, why (with auto: the last STATUS's reason, "auto" before
  // the first change); changes, the server's changes on this subscription; requested, the
  // viewer's choice ('auto' or a level); history, the last changes {at, lod, previous, reason}.
  lod: { level: null, auto: false, reason: '', changes: 0, requested: parseLod(params.get('lod')), history: [] },
  stretch: params.get('stretch') !== '0',
  playback: null,           // the last PLAYBACK_STATE of the selected stream
  errors: [],               // {at, source: 'server'|'client', code, codeName, related_type, stream_id, text}
  webgl: false,
  gpuMemory: null,          // three's count of live GPU geometries and textures
  streamEvent: null,        // the last thing that happened to the selected stream (removed, ended, …)
  // Per-frame updates: requested, 'meshopt' or 'draco' (?updates=draco); format, the one in use
  // ('meshopt' or 'draco': what the server grants and the stream's record allow, then what the
  // last update decoded was); counts, the frames decoded by kind (frame-decode.js); decodeMs,
  // per kind the last DECODE_TIMES_KEPT decode times, oldest first (meshopt: both kinds).
  updates: {
    requested: UPDATES, format: null,
    counts: { keyframe: 0, meshopt_chained: 0, meshopt_keyframe: 0, draco: 0 },
    decodeMs: { keyframe: [], meshopt: [], draco: [] },
  },
};
window.handcast = hc;

function recordError(e) {
  hc.errors.push({ at: Date.now(), ...e });
  if (hc.errors.length > MAX_ERRORS_KEPT) hc.errors.splice(0, hc.errors.length - MAX_ERRORS_KEPT);
  console.warn(`handcast ${e.source} error ${e.codeName}: ${e.text}`);
}

// --- scene ------------------------------------------------------------------------------------
const canvas = $('view');
const renderer = new WebGLRenderer({ canvas, antialias: true });
renderer.setPixelRatio(window.devicePixelRatio);
hc.webgl = renderer.getContext() !== null;
const scene = new Scene();
scene.background = new Color(0x3c3f44);
const camera = new PerspectiveCamera(35, 1, 0.005, 20);
camera.position.set(0, 0.1, 0.5);
const controls = new OrbitControls(camera, canvas);
controls.enableDamping = true;
scene.add(new HemisphereLight(0xffffff, 0x404048, 1.6));
scene.add(new AmbientLight(0xffffff, 0.25));
const key = new DirectionalLight(0xffffff, 2.2);
key.position.set(0.6, 1.0, 0.8);
const rim = new DirectionalLight(0xbfd4ff, 0.9);
rim.position.set(-0.8, 0.3, -0.6);
scene.add(key, rim);
const hand = new HandMesh();
hand.setShowStretch(hc.stretch);
scene.add(hand.mesh);
let fitCamera = true;

function resize() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.floor(w * renderer.getPixelRatio()) || canvas.height !== Math.floor(h * renderer.getPixelRatio())) {
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(1, h);
    camera.updateProjectionMatrix();
  }
}

function frameTheHand() {
  const local = hand.geometry.boundingSphere;
  if (!local || !(local.radius > 0)) return;
  hand.mesh.updateMatrixWorld();
  const s = local.clone().applyMatrix4(hand.mesh.matrixWorld);  // where the root puts the hand
  const distance = s.radius / Math.sin((camera.fov * Math.PI) / 360) * 1.15;
  const dir = new Vector3(0.25, 0.2, 1).normalize();
  controls.target.copy(s.center);
  camera.position.copy(s.center).addScaledVector(dir, distance);
  camera.near = distance / 100;
  camera.far = distance * 10;
  camera.updateProjectionMatrix();
  controls.update();
}

// --- frames -----------------------------------------------------------------------------------
// One DRACOLoader for the page's life; one worker keeps the decodes in arrival order.
const loader = new DRACOLoader();
loader.setDecoderPath('draco/');
loader.setWorkerLimit(1);
loader.preload();

let sub = null;             // {generation, stream_id, name, lod, auto, stretch, keyframe, keyframeLod, awaitingKeyframe}
let generation = 0;
// keyframe: the newest keyframe waiting; delta: the newest Draco update (newest wins); chain:
// every meshopt update waiting, in order (each may be against the one before: none is dropped;
// a keyframe makes the older ones obsolete, as in the server's queue).
const pending = { keyframe: null, delta: null, chain: [] };
let decoding = false;
let toDisplay = null;       // capture_us of the newest frame applied but not drawn yet
const second = { frames: 0, bytes: 0, received: 0, start: performance.now() };
// The subscribed stream's frames that arrived and are not acknowledged yet: {stream_id, waiting:
// [{sequence, lod, bytes, send_us, arrivedMs}], highest: the highest sequence acknowledged}. Kept
// across SUBSCRIBEs to the same stream (one subscription on the server, whose options changed),
// new for another stream.
let acks = null;

function onFrame(m, info) {
  hc.framesReceived++;
  if (!sub || m.stream_id !== sub.stream_id) return;  // after UNSUBSCRIBE: not acknowledged
  const bytes = info?.bytes ?? FRAME_HEADER_BYTES + m.payload.length;
  m.ackRecord = { sequence: m.sequence, lod: m.lod, bytes, send_us: m.send_us, asked: m.ack, arrivedMs: info?.arrivedMs ?? performance.now() };
  if (conn.canAck && acks) acks.waiting.push(m.ackRecord);
  if (!sub.auto && m.lod !== sub.lod) return settleAcks();  // in flight from before a change of the fixed level
  hc.droppedByServer += m.dropped_since_last;
  second.bytes += bytes;
  second.received++;
  if (m.keyframe) {
    if (pending.keyframe) hc.droppedByViewer++;
    if (pending.delta) hc.droppedByViewer++;
    pending.keyframe = m;
    pending.delta = null;
    hc.droppedByViewer += pending.chain.length;
    pending.chain = [];
  } else {
    if (sub.awaitingKeyframe && !pending.keyframe && !decoding) return settleAcks();  // nothing to apply it to
    if (isMeshoptUpdate(splitFramePayload(m).draco)) {
      pending.chain.push(m);
    } else {
      if (pending.delta) hc.droppedByViewer++;
      pending.delta = m;
    }
  }
  return pump();
}

function sendAck(f, decodeUs) {
  if (!acks) return;
  const sparse = conn.sparseAcks;
  const covered = acks.waiting.filter((w) => w.sequence <= f.sequence);
  if (sparse && !covered.some((w) => w.asked)) return;  // not asked for: waits for one that is
  if (f.sequence > acks.highest && conn.send({
    type: 'FRAME_ACK', stream_id: acks.stream_id, sequence: f.sequence, lod: f.lod, bytes: f.bytes,
    decode_us: Math.max(0, Math.min(0xffffffff, Math.round(decodeUs))), send_us: f.send_us,
    frames: sparse ? Math.min(0xffff, Math.max(1, covered.length)) : 0,
  })) {
    hc.acksSent++;
    acks.highest = f.sequence;
  }
  acks.waiting = acks.waiting.filter((w) => w.sequence > f.sequence);
}

// A decoded frame: acknowledged at once, with the time from its arrival.
function ackDecoded(m) {
  const r = m.ackRecord;
  if (acks && r && acks.waiting.includes(r)) sendAck(r, (performance.now() - r.arrivedMs) * 1000);
}

// Every frame that arrived and is still unacknowledged: one ack of the newest covers them all.
function flushAcks() {
  if (!acks || acks.waiting.length === 0) return;
  let newest = acks.waiting[0];
  for (const f of acks.waiting) if (f.sequence > newest.sequence) newest = f;
  sendAck(newest, 0);
}

// When nothing waits or decodes, no frame that arrived may stay unacknowledged.
function settleAcks() {
  if (!decoding && !pending.keyframe && !pending.delta && pending.chain.length === 0) flushAcks();
}

// The diagonal of the bounding box of x, y, z triples (a check that updates decode to the hand,
// for the tests: a wrong grid or vertex order gives a very different box).
function extentOf(p) {
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < p.length; i += 3)
    for (let a = 0; a < 3; a++) {
      if (p[i + a] < lo[a]) lo[a] = p[i + a];
      if (p[i + a] > hi[a]) hi[a] = p[i + a];
    }
  return Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
}

const median = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length ? s[Math.floor((s.length - 1) / 2)] : NaN;
};

// A frame decoded: counted by kind, its decode time kept, and (?keepFrames) its vertex data.
const kept = [];
function noteDecoded(m, result, decodeMs) {
  const u = hc.updates;
  const kind = m.keyframe ? 'keyframe' : result.kind;
  u.counts[kind]++;
  const family = kind.startsWith('meshopt') ? 'meshopt' : kind;
  if (family !== 'keyframe') u.format = family;
  const times = u.decodeMs[family];
  times.push(decodeMs);
  if (times.length > DECODE_TIMES_KEPT) times.shift();
  if (KEEP_FRAMES === 0) return;
  kept.push({
    sequence: String(m.sequence), lod: m.lod, kind,
    positions: result.positions.slice(), stretch: result.stretch ? result.stretch.slice() : null,
  });
  if (kept.length > KEEP_FRAMES) kept.shift();
}
hc.keptFrames = () => kept.map(({ sequence, lod, kind }) => ({ sequence, lod, kind }));
hc.keptFrame = (sequence) => {
  const f = kept.find((k) => k.sequence === String(sequence));
  return f ? { ...f, positions: Array.from(f.positions), stretch: f.stretch ? Array.from(f.stretch) : null } : null;
};

function pump() {
  if (decoding || !sub) return;
  const m = pending.keyframe ?? pending.chain[0] ?? pending.delta;
  if (!m) return settleAcks();
  if (m === pending.keyframe) pending.keyframe = null;
  else if (m === pending.chain[0]) pending.chain.shift();
  else pending.delta = null;
  const s = sub, gen = s.generation;
  // An update needs the keyframe of its level (with auto, a level's frames start with its keyframe).
  if (!m.keyframe && (!s.keyframe || s.keyframeLod !== m.lod)) return pump();
  decoding = true;
  const stream = streamsById.get(s.stream_id);
  // A root frame (PROTOCOL.md section 5): the mesh is about the hand's root; the root places it.
  const { root, draco } = splitFramePayload(m);
  const started = performance.now();
  const work = m.keyframe ? decodeKeyframe(loader, draco, stream, m.sequence)
    : decodeDelta(loader, draco, s.keyframe, stream, m.sequence);
  work.then((result) => {
    const decodeMs = performance.now() - started;
    if (!sub || sub.generation !== gen) return;
    noteDecoded(m, result, decodeMs);
    hand.setRoot(root);
    hc.root = root;  // where the server's root frame puts the hand (null: absolute frames)
    if (m.keyframe) {
      s.keyframe = result;  // what later delta frames decode against
      s.keyframeLod = m.lod;
      s.awaitingKeyframe = false;
      hc.lod.level = m.lod;
      hand.applyKeyframe(result);
      hc.keyframesDecoded++;
      hc.vertexCount = result.vertexCount;
      if (fitCamera) { frameTheHand(); fitCamera = false; }
    } else {
      hand.applyDelta(result);
    }
    hc.frameExtentM = extentOf(result.positions);
    if (m.keyframe) hc.keyframeExtentM = hc.frameExtentM;
    hc.framesDecoded++;
    // A keyframe whose update is already waiting (a joiner's or a new level's keyframe is the
    // level's last interval keyframe, up to K ticks old, followed at once by the current update)
    // gets no latency figure of its own: the update's is the one that counts.
    const next = pending.chain[0] ?? pending.delta;
    const superseded = m.keyframe && next && next.lod === m.lod && next.sequence > m.sequence;
    if (!superseded) toDisplay = m.capture_us;
    ackDecoded(m);
  }).catch((e) => {
    hc.decodeErrors++;
    recordError({ source: 'client', code: 0, codeName: 'decode', related_type: MessageType.FRAME, stream_id: m.stream_id, text: String(e.message ?? e) });
    if (sub && sub.generation === gen) {
      s.keyframe = null;
      s.awaitingKeyframe = true;
      conn.send({ type: 'KEYFRAME_REQUEST', stream_id: s.stream_id });
    }
  }).finally(() => {
    decoding = false;
    pump();
  });
}

// --- streams and subscription -----------------------------------------------------------------
const streamsById = new Map();

function streamByName(name) {
  for (const s of streamsById.values()) if (s.name === name) return s;
  return null;
}

/** Whether stream record `s` offers its mesh without wrinkles (the option no_wrinkles). */
function offersNoWrinkles(s) {
  return !!s && (s.options & SubscribeOption.no_wrinkles) !== 0;
}

function subscribe() {
  const s = streamByName(hc.selected);
  if (!s || !conn.open) return;
  const requested = hc.lod.requested;
  // auto needs the server's auto_lod and frame_ack; without them, a fixed level.
  const auto = requested === 'auto' && conn.canAutoLod;
  const lod = auto ? AUTO_LOD_ANY : Math.max(0, Math.min(s.vertex_counts.length - 1, requested === 'auto' ? FALLBACK_LOD : requested));
  if (sub && sub.stream_id !== s.stream_id && streamsById.has(sub.stream_id)) {
    flushAcks();  // what arrived of the old stream, acknowledged while it is still subscribed
    conn.send({ type: 'UNSUBSCRIBE', stream_id: sub.stream_id });
  }
  const stretch = hc.stretch && s.has_stretch;
  const options = !hc.wrinkles && offersNoWrinkles(s) ? SubscribeOption.no_wrinkles : 0;
  if (!sub || sub.stream_id !== s.stream_id) {
    hc.playback = null;
    fitCamera = true;
    hc.lod.level = null;
    acks = { stream_id: s.stream_id, waiting: [], highest: 0n };
  }
  sub = { generation: ++generation, stream_id: s.stream_id, name: s.name, lod, auto, stretch, options, keyframe: null, keyframeLod: null, awaitingKeyframe: true };
  pending.keyframe = pending.delta = null;
  pending.chain = [];
  hc.subscribed = { stream_id: s.stream_id, name: s.name, lod, auto, stretch, options };
  // Until an update is decoded: what the server granted and the record allow.
  hc.updates.format = conn.canMeshopt && s.delta_format === 'from_keyframe' ? 'meshopt' : 'draco';
  // The server starts an auto subscription at level 0, and each SUBSCRIBE starts it afresh.
  Object.assign(hc.lod, {
    auto, changes: 0, history: [],
    reason: auto ? 'auto' : requested === 'auto' ? 'fixed: the server does not choose levels (no capability auto_lod)' : 'fixed',
  });
  hc.streamEvent = null;
  conn.send({ type: 'SUBSCRIBE', stream_id: s.stream_id, stream_name: '', lod, want_stretch: stretch, want_normals: true, auto_lod: auto, options });
  settleAcks();  // frames of the old subscription's options that arrived and were dropped above
  renderStreams();
}

function select(name) {
  hc.selected = name;
  const url = new URL(location.href);
  url.searchParams.set('stream', name);
  history.replaceState(null, '', url);
  subscribe();
}

function setStreams(list) {
  streamsById.clear();
  for (const s of list) streamsById.set(s.stream_id, s);
  if (!hc.selected || !streamByName(hc.selected)) {
    const preferred = params.get('stream');
    const pick = streamByName(preferred) ?? streamByName('hand') ?? list[0];
    if (pick && (!hc.selected || preferred === pick.name || !sub)) hc.selected = pick.name;
  }
  sub = null;  // a STREAM_LIST starts (or restarts) the session's view: subscribe afresh
  subscribe();
  renderStreams();
}

function advertise(s) {
  streamsById.set(s.stream_id, s);
  if (s.name === hc.selected && (!sub || sub.stream_id !== s.stream_id)) subscribe();
  if (sub && s.stream_id === sub.stream_id) noteStreamState(s);
  renderStreams();
}

function removed(id) {
  const s = streamsById.get(id);
  streamsById.delete(id);
  if (sub && sub.stream_id === id) {
    hc.streamEvent = `stream "${s?.name ?? id}" was removed by the server`;
    sub = null;
    acks = null;  // its subscription ended with it: nothing to acknowledge
    hc.subscribed = null;
    hc.playback = null;
  }
  renderStreams();
}

function noteStreamState(s) {
  if (s.state === 'ended') hc.streamEvent = `replay "${s.name}" ended`;
  else if (s.state === 'publisher_gone') hc.streamEvent = `the publisher of "${s.name}" left: holding its last pose`;
  else if (s.state === 'waiting') hc.streamEvent = `"${s.name}" is waiting for a publisher`;
  else hc.streamEvent = null;
}

const STATE_TEXT = { playing: 'playing', paused: 'paused', publisher_gone: 'publisher gone', ended: 'ended', waiting: 'waiting for publisher' };

function renderStreams() {
  hc.streams = [...streamsById.values()];
  const ul = $('streams');
  ul.replaceChildren();
  if (streamsById.size === 0) {
    const li = document.createElement('li');
    li.className = 'muted';
    li.textContent = conn.open ? 'no streams on this server' : 'not connected';
    ul.append(li);
  }
  for (const s of streamsById.values()) {
    const li = document.createElement('li');
    li.className = 'stream' + (s.name === hc.selected ? ' selected' : '');
    li.dataset.name = s.name;
    const who = s.kind === 'live' ? (s.publisher_present ? 'publisher connected' : 'no publisher') : 'from a recording';
    li.innerHTML = '<span class="name"></span><span class="badge"></span><div class="detail"></div>';
    li.querySelector('.name').textContent = s.name;
    const badge = li.querySelector('.badge');
    badge.textContent = s.kind;
    badge.classList.add(s.kind);
    li.querySelector('.detail').textContent =
      `${STATE_TEXT[s.state]} · ${who}${s.recording ? ' · ● rec' : ''} · ${s.rig || 'rig?'} · ${s.vertex_counts.join('/')} vertices`;
    li.addEventListener('click', () => select(s.name));
    ul.append(li);
  }
  const s = streamByName(hc.selected);
  const lodSel = $('lod');
  lodSel.replaceChildren();
  lodSel.disabled = !s;
  if (s) {
    const auto = document.createElement('option');
    auto.value = 'auto';
    auto.textContent = conn.canAutoLod || !conn.open ? 'auto · the server chooses' : 'auto · not offered by this server';
    lodSel.append(auto);
    s.vertex_counts.forEach((n, i) => {
      const o = document.createElement('option');
      o.value = String(i);
      o.textContent = `${i} · ${n.toLocaleString('en')} vertices`;
      lodSel.append(o);
    });
    const r = hc.lod.requested;
    lodSel.value = sub?.auto || (!sub && r === 'auto') ? 'auto' : String(sub?.lod ?? Math.min(r, s.vertex_counts.length - 1));
  }
  $('stretch').disabled = !!s && !s.has_stretch;
  // The switch exists only where the stream offers the mesh without wrinkles.
  const offered = offersNoWrinkles(s);
  const wr = $('wrinkles');
  $('wrinkles-label').hidden = !offered;
  wr.disabled = !offered;
  wr.checked = hc.wrinkles;
  $('timeline').hidden = !s || s.kind !== 'replay';
  publishing.update(s);
}

// --- replay control ---------------------------------------------------------------------------
let playbackAt = 0;  // performance.now() when hc.playback arrived
let dragging = false;
let lastSeekSent = 0;

function control(action, value = 0) {
  if (!sub) return false;
  const note = $('control-note');
  if (!(hc.roles & Role.controller)) {
    note.className = 'small';
    note.textContent = 'this session has no controller role (token?); the server will refuse';
  }
  return conn.send({ type: 'PLAYBACK_CONTROL', stream_id: sub.stream_id, action, value });
}
hc.control = control;

function onPlaybackState(m) {
  if (!sub || m.stream_id !== sub.stream_id) return;
  hc.playback = { playing: m.playing, loop: m.loop, speed: m.speed, position_s: m.position_s, duration_s: m.duration_s, at: Date.now() };
  playbackAt = performance.now();
  $('loop').checked = m.loop;
  const speed = $('speed');
  if ([...speed.options].some((o) => Number(o.value) === m.speed)) speed.value = String(m.speed);
  $('seek').max = String(m.duration_s);
  if (hc.streamEvent?.startsWith('replay')) hc.streamEvent = null;
  updateTimeline();
}

function playbackPosition() {
  const p = hc.playback;
  if (!p) return 0;
  if (!p.playing) return p.position_s;
  let t = p.position_s + ((performance.now() - playbackAt) / 1000) * p.speed;
  if (p.duration_s > 0) t = p.loop ? t % p.duration_s : Math.min(t, p.duration_s);
  return t;
}

// A replay that does not loop stops at its end: the server's state says so, or, between its
// states (it sends none when the end is reached), the position extrapolated from the last one.
function replayEnded() {
  const p = hc.playback;
  if (!p || p.loop || !(p.duration_s > 0)) return false;
  return playbackPosition() >= p.duration_s - 1e-3;
}

function updateTimeline() {
  if (!hc.playback) { $('time').textContent = '— / — s'; return; }
  const ended = replayEnded();
  if (ended && !hc.streamEvent) hc.streamEvent = `replay "${sub.name}" ended`;
  $('play').textContent = hc.playback.playing && !ended ? '❚❚' : '▶';
  const t = playbackPosition();
  if (!dragging) $('seek').value = String(t);
  $('time').textContent = `${(dragging ? Number($('seek').value) : t).toFixed(1)} / ${hc.playback.duration_s.toFixed(1)} s`;
}

$('play').addEventListener('click', () => control(hc.playback?.playing && !replayEnded() ? 'pause' : 'play'));
$('speed').addEventListener('change', (e) => control('speed', Number(e.target.value)));
$('loop').addEventListener('change', (e) => control('loop', e.target.checked ? 1 : 0));
const seek = $('seek');
seek.addEventListener('pointerdown', () => { dragging = true; });
seek.addEventListener('input', () => {
  dragging = true;
  const now = performance.now();
  if (now - lastSeekSent > 100) { lastSeekSent = now; control('seek', Number(seek.value)); }
});
seek.addEventListener('change', () => { dragging = false; control('seek', Number(seek.value)); });

// --- options --------------------------------------------------------------------------------
function setLod(choice) {
  hc.lod.requested = parseLod(String(choice));
  const url = new URL(location.href);
  url.searchParams.set('lod', String(hc.lod.requested));
  history.replaceState(null, '', url);
  subscribe();
}
$('lod').addEventListener('change', (e) => setLod(e.target.value));
$('stretch').checked = hc.stretch;
$('stretch').addEventListener('change', (e) => {
  hc.stretch = e.target.checked;
  hand.setShowStretch(hc.stretch);
  subscribe();  // asks for the stretch attribute, or stops it (fewer bytes)
});
$('wrinkles').addEventListener('change', (e) => {
  hc.wrinkles = e.target.checked;
  const url = new URL(location.href);
  if (hc.wrinkles) url.searchParams.delete('wrinkles'); else url.searchParams.set('wrinkles', 'off');
  history.replaceState(null, '', url);
  subscribe();  // the same stream, the other variant (its keyframe comes next)
});
const tokenInput = $('token');
tokenInput.value = params.get('token') ?? sessionStorage.getItem('handcast-token') ?? '';
tokenInput.addEventListener('change', () => {
  sessionStorage.setItem('handcast-token', tokenInput.value);
  conn.setToken(tokenInput.value);
});
hc.select = select;
hc.setLod = setLod;  // 'auto' or a level

// --- the session ------------------------------------------------------------------------------
const conn = new Connection({
  url: params.get('ws') ?? defaultUrl(location),
  token: tokenInput.value,
  updates: UPDATES,
  handlers: {
    onState(state, detail) {
      hc.connection = state;
      hc.connectionDetail = detail;
      hc.reconnects = conn.reconnects;
      hc.serverUrl = conn.url;
      if (state !== 'open') { sub = null; hc.subscribed = null; acks = null; }
      renderStreams();
    },
    onWelcome(w) {
      hc.sessions++;
      hc.roles = w.roles;
      hc.serverCapabilities = w.capabilities;
      $('control-note').textContent = (w.roles & Role.controller) ? '' : 'no controller role: playback control needs the token';
    },
    onError(e) { recordError(e); },
    onMessage(m, info) {
      switch (m.type) {
        case 'FRAME': return onFrame(m, info);
        case 'STATUS': return onStatus(m);
        case 'STREAM_LIST': return setStreams(m.streams);
        case 'STREAM_ADVERTISE': return advertise(m.stream);
        case 'STREAM_REMOVED': return removed(m.stream_id);
        case 'PLAYBACK_STATE': return onPlaybackState(m);
        case 'ERROR': {
          const e = { source: 'server', code: m.code, codeName: errorCodeName(m.code), related_type: m.related_type, stream_id: m.stream_id, text: m.text };
          recordError(e);
          if (m.related_type === MessageType.PLAYBACK_CONTROL) {
            const note = $('control-note');
            note.className = 'small';
            note.textContent = `refused (${e.codeName}): ${m.text}`;
          }
          if (m.related_type === MessageType.PUBLISH_SAMPLE) publishing.refused(e);
          return undefined;
        }
        default: return undefined;
      }
    },
  },
});
const publishing = setUpXrPublishing({ renderer, conn, hc, recordError, streamByName });

// STATUS: JSON for a person, except {"type": "lod", ...}: the server changed the level of an auto
// subscription (PROTOCOL.md section 7, adaptive level of detail).
function onStatus(m) {
  let j;
  try { j = JSON.parse(m.text); } catch { return; }
  if (j?.type !== 'lod' || !sub?.auto || j.stream_id !== sub.stream_id) return;
  hc.lod.reason = String(j.reason ?? '');
  hc.lod.changes++;
  hc.lod.history.push({ at: Date.now(), lod: j.lod, previous: j.previous, reason: hc.lod.reason });
  if (hc.lod.history.length > LOD_HISTORY_KEPT) hc.lod.history.shift();
}

// --- overlay and render loop ------------------------------------------------------------------
function updateOverlay(now) {
  const dt = (now - second.start) / 1000;
  if (dt >= 1) {
    hc.fps = second.frames / dt;
    hc.bytesPerFrame = second.received ? second.bytes / second.received : 0;
    second.frames = second.bytes = second.received = 0;
    second.start = now;
    hc.clockOffsetMs = conn.offsetUs / 1000;
    hc.gpuMemory = { ...renderer.info.memory };
    hc.rttMs = conn.rttUs === null ? null : conn.rttUs / 1000;
    const c = hc.connection === 'open' ? `open${hc.reconnects ? ` (${hc.reconnects} reconnects)` : ''}` : hc.connection;
    $('o-connection').textContent = c;
    $('o-stream').textContent = sub ? sub.name : '—';
    const level = hc.lod.level === null ? '—' : String(hc.lod.level);
    const lodText = !sub ? '—' : sub.auto ? `${level} · auto: ${hc.lod.reason}` : `${level} · ${hc.lod.reason}`;
    const oLod = $('o-lod');
    oLod.textContent = lodText;
    oLod.title = lodText;
    $('o-fps').textContent = hc.fps.toFixed(1);
    $('o-latency').textContent = hc.lastLatencyMs === null ? '—'
      : `${hc.lastLatencyMs.toFixed(1)} ms (clock offset ${hc.clockOffsetMs.toFixed(1)} ms${hc.rttMs === null ? '' : `, rtt ${hc.rttMs.toFixed(1)}`})`;
    $('o-bytes').textContent = hc.bytesPerFrame ? `${Math.round(hc.bytesPerFrame).toLocaleString('en')} B` : '—';
    $('o-dropped').textContent = `${hc.droppedByServer} by server · ${hc.droppedByViewer} here`;
    $('o-vertices').textContent = hc.vertexCount ? hc.vertexCount.toLocaleString('en') : '—';
    $('o-updates').textContent = updatesText();
    const banner = $('banner');
    const problem = hc.connection !== 'open' ? `disconnected: ${hc.connectionDetail}` : hc.streamEvent;
    banner.hidden = !problem;
    banner.className = hc.connection !== 'open' ? 'bad' : '';
    banner.textContent = problem ?? '';
  }
  if (sub && streamByName(hc.selected)?.kind === 'replay') updateTimeline();
}

// "meshopt · 97 % chained · decode 0.31 ms" (the median of the kept decode times).
function updatesText() {
  const u = hc.updates;
  if (!sub || !u.format) return '—';
  const parts = [u.format === 'meshopt' ? 'meshopt' : `draco ${streamsById.get(sub.stream_id)?.delta_format ?? ''}`.trim()];
  const meshopt = u.counts.meshopt_chained + u.counts.meshopt_keyframe;
  if (u.format === 'meshopt' && meshopt > 0) parts.push(`${Math.round((100 * u.counts.meshopt_chained) / meshopt)} % chained`);
  const times = u.decodeMs[u.format];
  if (times.length) parts.push(`decode ${median(times).toFixed(2)} ms`);
  if (u.requested === 'draco') parts.push('(?updates=draco)');
  else if (u.format !== 'meshopt') parts.push('(meshopt not offered)');
  return parts.join(' · ');
}

renderer.setAnimationLoop((time, xrFrame) => {
  resize();
  controls.update();
  publishing.onXrFrame(xrFrame);
  renderer.render(scene, camera);
  if (toDisplay !== null) {
    // Only once a PONG measured the clock offset (WELCOME's estimate is off by the one-way delay).
    if (conn.rttUs !== null) {
      hc.lastLatencyMs = Number(nowUs() + BigInt(Math.round(conn.offsetUs)) - toDisplay) / 1000;
      hc.recentLatenciesMs.push(hc.lastLatencyMs);
      if (hc.recentLatenciesMs.length > LATENCIES_KEPT) hc.recentLatenciesMs.shift();
      hc.latencySamples++;
      // The offset and rtt this figure was computed with (the overlay refreshes them only each second).
      hc.clockOffsetMs = conn.offsetUs / 1000;
      hc.rttMs = conn.rttUs / 1000;
    }
    hc.framesDisplayed++;
    second.frames++;
    toDisplay = null;
  }
  updateOverlay(performance.now());
});
window.addEventListener('resize', resize);
hc.selected = params.get('stream');
conn.start();
