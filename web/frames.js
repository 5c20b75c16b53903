// frames.js: decoding of particle frames into typed arrays.
//
// .mpsf (service contract, little-endian):
//   "MPSF", u32 version = 1, u32 N, u32 reserved, f64 t,
//   f32[N] x, z, u, w, pressure, u8[N] kind (0 water, 1 air, 2 wall, 3 dummy),
//   u8[N] flags (bit 0: free surface).
// The arrays are views on the fetched buffer (no copy) when the machine is
// little-endian, which every browser platform is; otherwise they are copied.
//
// .vtp (VTK XML PolyData, appended raw data, UInt64 headers, as jobs/frames.cpp writes
// it) is read only for the point arrays that .mpsf lacks (eddy_viscosity).

export const KIND = Object.freeze({ WATER: 0, AIR: 1, WALL: 2, DUMMY: 3 });
export const FLAG_FREE_SURFACE = 1;

const HEADER_BYTES = 24;
const LITTLE_ENDIAN = new Uint8Array(new Uint32Array([1]).buffer)[0] === 1;

/**
 * @typedef {object} Frame
 * @property {number} t   simulated time (s)
 * @property {number} n   particle count
 * @property {Float32Array} x @property {Float32Array} z
 * @property {Float32Array} u @property {Float32Array} w
 * @property {Float32Array} p
 * @property {Uint8Array} kind @property {Uint8Array} flags
 * @property {number} bytes  memory held
 * @property {Float32Array|null} [nu_t]  eddy viscosity, once read from the .vtp
 */

function f32(buffer, offset, n) {
  if (LITTLE_ENDIAN) return new Float32Array(buffer, offset, n);
  const view = new DataView(buffer, offset, 4 * n);
  const out = new Float32Array(n);
  for (let i = 0; i < n; i++) out[i] = view.getFloat32(4 * i, true);
  return out;
}

/** Decodes a .mpsf frame; throws Error with a reason on a malformed buffer. */
export function decodeMpsf(buffer) {
  if (buffer.byteLength < HEADER_BYTES) throw new Error("frame too short");
  const view = new DataView(buffer);
  const magic = String.fromCharCode(view.getUint8(0), view.getUint8(1), view.getUint8(2), view.getUint8(3));
  if (magic !== "MPSF") throw new Error("not an MPSF frame");
  const version = view.getUint32(4, true);
  if (version !== 1) throw new Error(`unsupported MPSF version ${version}`);
  const n = view.getUint32(8, true);
  const expected = HEADER_BYTES + 22 * n;
  if (buffer.byteLength !== expected) {
    throw new Error(`frame of ${n} particles should be ${expected} bytes, got ${buffer.byteLength}`);
  }
  const t = view.getFloat64(16, true);
  let o = HEADER_BYTES;
  const x = f32(buffer, o, n); o += 4 * n;
  const z = f32(buffer, o, n); o += 4 * n;
  const u = f32(buffer, o, n); o += 4 * n;
  const w = f32(buffer, o, n); o += 4 * n;
  const p = f32(buffer, o, n); o += 4 * n;
  const kind = new Uint8Array(buffer, o, n); o += n;
  const flags = new Uint8Array(buffer, o, n);
  return { t, n, x, z, u, w, p, kind, flags, bytes: buffer.byteLength, nu_t: null };
}

/**
 * Reads one Float32 point array (e.g. "eddy_viscosity") of a .vtp with appended raw
 * data and UInt64 (or UInt32) block headers. Returns null if the file has no such array.
 */
export function readVtpArray(buffer, name) {
  const bytes = new Uint8Array(buffer);
  const marker = findBytes(bytes, "<AppendedData");
  if (marker < 0) throw new Error("no AppendedData in .vtp");
  const head = new TextDecoder().decode(bytes.subarray(0, marker));
  const underscore = bytes.indexOf(0x5f /* _ */, marker);
  if (underscore < 0) throw new Error("no appended data start in .vtp");
  const base = underscore + 1;
  const header64 = !/header_type="UInt32"/.test(head);
  const re = /<DataArray\b([^>]*)>/g;
  let m;
  while ((m = re.exec(head))) {
    const attrs = m[1];
    if (attr(attrs, "Name") !== name) continue;
    if (attr(attrs, "type") !== "Float32") throw new Error(`${name} is not Float32`);
    const offset = Number(attr(attrs, "offset"));
    const view = new DataView(buffer);
    const start = base + offset;
    const count = header64 ? Number(view.getBigUint64(start, true)) : view.getUint32(start, true);
    const dataStart = start + (header64 ? 8 : 4);
    const n = count / 4;
    const out = new Float32Array(n);
    for (let i = 0; i < n; i++) out[i] = view.getFloat32(dataStart + 4 * i, true);
    return out;
  }
  return null;
}

function attr(attrs, key) {
  const m = new RegExp(`\\b${key}="([^"]*)"`).exec(attrs);
  return m ? m[1] : null;
}

function findBytes(haystack, text) {
  const needle = new TextEncoder().encode(text);
  outer: for (let i = 0; i + needle.length <= haystack.length; i++) {
    for (let j = 0; j < needle.length; j++) if (haystack[i + j] !== needle[j]) continue outer;
    return i;
  }
  return -1;
}
