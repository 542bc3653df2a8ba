// The displayed hand: one three.js mesh whose buffers are sized at a keyframe and refilled in
// place by every frame after it (no per-frame GPU buffer or typed-array allocation while the
// vertex count stays the same). Smooth shading from per-vertex normals: the keyframe's, then
// recomputed from the triangles for each delta frame (delta frames carry no normals).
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

  /** A keyframe (frame-decode.js decodeKeyframe): connectivity, positions, normals, stretch. */
  applyKeyframe(kf) {
    const n = kf.vertexCount;
    if (n !== this.vertexCount || kf.index.length !== this.indexCount) this.resize(n, kf.index.length);
    const g = this.geometry;
    g.index.array.set(kf.index);
    g.index.needsUpdate = true;
    g.attributes.position.array.set(kf.positions);
    g.attributes.position.needsUpdate = true;
    if (kf.normals && kf.normals.length === 3 * n) {
      g.attributes.normal.array.set(kf.normals);
      g.attributes.normal.needsUpdate = true;
    } else {
      g.computeVertexNormals();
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
    g.computeVertexNormals();
    if (d.stretch) {
      this.stretch.set(d.stretch);
      if (this.showStretch && this.hasStretch) this.updateColours();
    }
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
    this.vertexCount = vertexCount;
    this.indexCount = indexCount;
  }

  clear() {
    this.mesh.visible = false;
  }
}
