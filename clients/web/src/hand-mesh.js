// The displayed hand: one three.js mesh whose buffers are sized at a keyframe and refilled in
// place by every frame after it (no per-frame GPU buffer or typed-array allocation while the
// vertex count stays the same). Smooth shading from per-vertex normals: the keyframe's, then
// recomputed from the triangles for each delta frame (delta frames carry no normals), welded
// across seams.
//
// The stretch map colours each vertex by the server's compression scalar c in [0, 1]
// (server/wrinkle/stretch_field: max(0, 1 − λ1)) on the ramp of the README's figure: blue (no
// compression) → cyan → green → yellow → red (compressed).
import {
  BufferAttribute, BufferGeometry, Color, DoubleSide, Mesh, MeshStandardMaterial, SRGBColorSpace,
} from 'three';

const RAMP_SRGB = [[0.15, 0.25, 1.0], [0.0, 0.8, 1.0], [0.2, 0.9, 0.2], [1.0, 0.9, 0.0], [1.0, 0.05, 0.0]];
const LUT_SIZE = 256;

function makeRamp() {
  const lut = new Float32Array(LUT_SIZE * 3);
  const c = new Color();
  for (let i = 0; i < LUT_SIZE; i++) {
    const t = (i / (LUT_SIZE - 1)) * (RAMP_SRGB.length - 1);
    const k = Math.min(RAMP_SRGB.length - 2, Math.floor(t));
    const f = t - k;
    const a = RAMP_SRGB[k], b = RAMP_SRGB[k + 1];
    c.setRGB(a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, a[2] + (b[2] - a[2]) * f, SRGBColorSpace);
    lut[3 * i] = c.r; lut[3 * i + 1] = c.g; lut[3 * i + 2] = c.b;  // linear, as three expects
  }
  return lut;
}
const RAMP = makeRamp();

export class HandMesh {
  constructor() {
    this.skin = new MeshStandardMaterial({ color: 0xd8a080, roughness: 0.55, metalness: 0, side: DoubleSide });
    this.stretchMaterial = new MeshStandardMaterial({ vertexColors: true, roughness: 0.6, metalness: 0, side: DoubleSide });
    this.geometry = new BufferGeometry();
    this.mesh = new Mesh(this.geometry, this.skin);
    this.mesh.frustumCulled = false;  // the bounds change every frame; the hand is always in view
    this.mesh.visible = false;
    this.vertexCount = 0;
    this.indexCount = 0;
    this.stretch = new Float32Array(0);
    this.weldOf = new Uint32Array(0);
    this.welded = false;
    this.hasStretch = false;
    this.showStretch = true;
  }

  setShowStretch(on) {
    this.showStretch = on;
    this.updateMaterial();
  }

  updateMaterial() {
    const colour = this.showStretch && this.hasStretch;
    this.mesh.material = colour ? this.stretchMaterial : this.skin;
    if (colour) this.updateColours();
  }

  /**
   * A root frame's root ({position_m, rotation} of splitFramePayload; null: none): the mesh's
   * own transform, so the decoded positions and normals (about the root) are shown where the
   * hand is.
   */
  setRoot(root) {
    if (root) {
      this.mesh.position.fromArray(root.position_m);
      this.mesh.quaternion.fromArray(root.rotation);
    } else {
      this.mesh.position.set(0, 0, 0);
      this.mesh.quaternion.identity();
    }
  }

  /** A keyframe (frame-decode.js decodeKeyframe): connectivity, positions, normals, stretch. */
  applyKeyframe(kf) {
    const n = kf.vertexCount;
    if (n !== this.vertexCount || kf.index.length !== this.indexCount) this.resize(n, kf.index.length);
    const g = this.geometry;
    g.index.array.set(kf.index);
    g.index.needsUpdate = true;
    g.attributes.position.array.set(kf.positions);
    g.attributes.position.needsUpdate = true;
    this.weld(kf.positions);
    if (kf.normals && kf.normals.length === 3 * n) {
      g.attributes.normal.array.set(kf.normals);
      g.attributes.normal.needsUpdate = true;
    } else {
      this.computeNormals();
    }
    this.hasStretch = !!kf.stretch;
    if (kf.stretch) this.stretch.set(kf.stretch);
    g.computeBoundingSphere();
    this.mesh.visible = true;
    this.updateMaterial();
  }

  /** A delta frame (decodeDelta) over the current keyframe. */
  applyDelta(d) {
    const g = this.geometry;
    g.attributes.position.array.set(d.positions);
    g.attributes.position.needsUpdate = true;
    this.computeNormals();
    if (d.stretch) {
      this.stretch.set(d.stretch);
      if (this.showStretch && this.hasStretch) this.updateColours();
    }
  }

  // Vertices that share a position in the keyframe (a mesh's seams: Draco keeps a vertex per
  // distinct attribute set) are one surface point: their normals are summed over all of them, so
  // a seam does not show as a crease. weldOf[v] is the first vertex at v's position.
  weld(positions) {
    const n = this.vertexCount;
    const first = new Map();
    let shared = 0;
    for (let v = 0; v < n; v++) {
      const key = `${positions[3 * v]},${positions[3 * v + 1]},${positions[3 * v + 2]}`;
      const w = first.get(key);
      if (w === undefined) { first.set(key, v); this.weldOf[v] = v; } else { this.weldOf[v] = w; shared++; }
    }
    this.welded = shared > 0;
  }

  // Smooth normals: area-weighted face normals summed per (welded) vertex, then normalised.
  // Written into the normal attribute in place; allocates nothing.
  computeNormals() {
    const g = this.geometry;
    const p = g.attributes.position.array, nrm = g.attributes.normal.array, idx = g.index.array;
    const weldOf = this.weldOf, welded = this.welded;
    nrm.fill(0);
    for (let t = 0; t < idx.length; t += 3) {
      const a = 3 * idx[t], b = 3 * idx[t + 1], c = 3 * idx[t + 2];
      const abx = p[b] - p[a], aby = p[b + 1] - p[a + 1], abz = p[b + 2] - p[a + 2];
      const acx = p[c] - p[a], acy = p[c + 1] - p[a + 1], acz = p[c + 2] - p[a + 2];
      const nx = aby * acz - abz * acy, ny = abz * acx - abx * acz, nz = abx * acy - aby * acx;
      const wa = welded ? 3 * weldOf[a / 3] : a, wb = welded ? 3 * weldOf[b / 3] : b, wc = welded ? 3 * weldOf[c / 3] : c;
      nrm[wa] += nx; nrm[wa + 1] += ny; nrm[wa + 2] += nz;
      nrm[wb] += nx; nrm[wb + 1] += ny; nrm[wb + 2] += nz;
      nrm[wc] += nx; nrm[wc + 1] += ny; nrm[wc + 2] += nz;
    }
    for (let v = 0; v < this.vertexCount; v++) {
      const w = welded ? 3 * weldOf[v] : 3 * v;
      const x = nrm[w], y = nrm[w + 1], z = nrm[w + 2];
      const len = Math.hypot(x, y, z) || 1;
      if (w !== 3 * v) { nrm[3 * v] = x / len; nrm[3 * v + 1] = y / len; nrm[3 * v + 2] = z / len; }
    }
    for (let v = 0; v < this.vertexCount; v++) {
      if (welded && weldOf[v] !== v) continue;
      const x = nrm[3 * v], y = nrm[3 * v + 1], z = nrm[3 * v + 2];
      const len = Math.hypot(x, y, z) || 1;
      nrm[3 * v] = x / len; nrm[3 * v + 1] = y / len; nrm[3 * v + 2] = z / len;
    }
    g.attributes.normal.needsUpdate = true;
  }

  updateColours() {
    const colour = this.geometry.attributes.color;
    if (!colour) return;
    const out = colour.array, s = this.stretch;
    for (let i = 0; i < this.vertexCount; i++) {
      const c = s[i];
      const k = 3 * Math.round((c > 1 ? 1 : c < 0 ? 0 : c) * (LUT_SIZE - 1));
      out[3 * i] = RAMP[k]; out[3 * i + 1] = RAMP[k + 1]; out[3 * i + 2] = RAMP[k + 2];
    }
    colour.needsUpdate = true;
  }

  resize(vertexCount, indexCount) {
    this.geometry.dispose();  // frees the GPU buffers of the old size
    const g = new BufferGeometry();
    g.setIndex(new BufferAttribute(new Uint32Array(indexCount), 1));
    g.setAttribute('position', new BufferAttribute(new Float32Array(3 * vertexCount), 3));
    g.setAttribute('normal', new BufferAttribute(new Float32Array(3 * vertexCount), 3));
    g.setAttribute('color', new BufferAttribute(new Float32Array(3 * vertexCount), 3));
    this.geometry = g;
    this.mesh.geometry = g;
    this.stretch = new Float32Array(vertexCount);
    this.weldOf = new Uint32Array(vertexCount);
    this.vertexCount = vertexCount;
    this.indexCount = indexCount;
  }

  clear() {
    this.mesh.visible = false;
  }
}
