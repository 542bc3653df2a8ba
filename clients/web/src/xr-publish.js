// "Publish my hand": where the browser offers WebXR hand tracking (a headset's browser, or a
// WebXR emulator), an immersive session reads the tracked joints every XR frame and sends them
// to the selected live stream as PUBLISH_SAMPLE format joint_poses (PROTOCOL.md section 5:
// XRHand joint order, metres, the reference space's axes, orientation x, y, z, w). The viewer
// keeps rendering the server's mesh inside the session, so the publisher sees its own hand.
import { Matrix4, Quaternion, Vector3 } from 'three';
import { nowUs } from '../../../protocol/js/handcast-protocol.mjs';

const MAX_JOINTS = 25;

function rigSide(rig) {
  if (/left/i.test(rig)) return 'left';
  if (/right/i.test(rig)) return 'right';
  return null;
}

export function setUpXrPublishing({ renderer, conn, hc, recordError, streamByName }) {
  const section = document.getElementById('xr');
  const button = document.getElementById('publish');
  const note = document.getElementById('xr-note');
  const poses = new Float32Array(16 * MAX_JOINTS);
  const m = new Matrix4(), p = new Vector3(), q = new Quaternion(), s = new Vector3();
  let supported = false;
  let session = null;
  let target = null;        // the live stream record being published to
  let minIntervalMs = 1000 / 60;
  let lastSentMs = 0;
  hc.xr = { supported: false, publishing: false, samplesSent: 0, refused: 0 };

  if (navigator.xr?.isSessionSupported) {
    navigator.xr.isSessionSupported('immersive-vr').then((ok) => {
      supported = ok;
      hc.xr.supported = ok;
      section.hidden = !ok;
      update(streamByName(hc.selected));
    }).catch(() => {});
  }

  function update(selected) {
    if (!supported) return;
    if (session) { button.textContent = 'Stop publishing'; button.disabled = false; return; }
    button.textContent = 'Publish my hand';
    const live = selected && selected.kind === 'live';
    button.disabled = !live;
    note.textContent = live
      ? `sends your ${rigSide(selected.rig) ?? ''} hand's joints to "${selected.name}"`
      : 'select a live stream to publish to';
  }

  async function start() {
    const selected = streamByName(hc.selected);
    if (!selected || selected.kind !== 'live') return;
    try {
      session = await navigator.xr.requestSession('immersive-vr', { requiredFeatures: ['hand-tracking'], optionalFeatures: ['local-floor'] });
    } catch (e) {
      note.textContent = `no hand-tracking session: ${e.message}`;
      return;
    }
    target = selected;
    minIntervalMs = 1000 / 60;
    renderer.xr.enabled = true;
    // local-floor: the poses are about the floor under the user, the hand ~1.2 m up; the
    // server's root frames (PROTOCOL.md section 5) show the mesh where the hand is, so in the
    // headset the mesh is on the publisher's own hand.
    renderer.xr.setReferenceSpaceType('local-floor');
    await renderer.xr.setSession(session);
    hc.xr.publishing = true;
    hc.xr.referenceSpace = 'local-floor';
    session.addEventListener('end', () => {
      session = null;
      target = null;
      renderer.xr.enabled = false;
      hc.xr.publishing = false;
      update(streamByName(hc.selected));
    });
    update(selected);
    note.textContent = `publishing to "${selected.name}"`;
  }

  button.addEventListener('click', () => { if (session) session.end(); else start(); });

  function onXrFrame(frame) {
    if (!frame || !session || !target) return;
    const now = performance.now();
    if (now - lastSentMs < minIntervalMs) return;
    const space = renderer.xr.getReferenceSpace();
    const side = rigSide(target.rig);
    for (const source of session.inputSources) {
      if (!source.hand || (side && source.handedness !== side)) continue;
      const count = Math.min(source.hand.size, MAX_JOINTS);
      if (!frame.fillPoses(source.hand.values(), space, poses)) continue;
      const joints = [];
      for (let i = 0; i < count; i++) {
        m.fromArray(poses, 16 * i).decompose(p, q, s);
        joints.push({ index: i, position_m: [p.x, p.y, p.z], orientation: [q.x, q.y, q.z, q.w] });
      }
      const sent = conn.send({
        type: 'PUBLISH_SAMPLE', stream_id: target.stream_id, stream_name: '', format: 'joint_poses',
        capture_us: nowUs(), joints,
      });
      if (sent) { hc.xr.samplesSent++; lastSentMs = now; }
      else recordError({ source: 'client', code: 0, codeName: 'xr', text: 'not connected: sample not sent' });
      return;
    }
  }

  // The server refused a sample (e.g. bad_sample: a format it does not take, or
  // publisher_exists): say so instead of sending on silently.
  function refused(e) {
    hc.xr.refused++;
    note.textContent = `the server refused the samples (${e.codeName}): ${e.text}`;
  }

  return { update, onXrFrame, refused };
}
