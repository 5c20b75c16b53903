// renderer.js: draws particles as round points, with WebGL when the browser has it and a
// 2D canvas otherwise. Both take the same input:
//   draw({n, x, z, index, palette, pointSize}, view)
// where index is a palette entry per particle (colour.js), palette RGBA bytes, and view
// maps world metres to canvas pixels: px = (x - x0) * scale, py = (z1 - z) * scale.

const VERTEX = `
attribute float a_x;
attribute float a_z;
attribute vec4 a_color;
uniform vec2 u_scale;   // world -> clip
uniform vec2 u_offset;
uniform mediump float u_size;   // device pixels (same precision as in the fragment shader)
varying vec4 v_color;
void main() {
  gl_Position = vec4(a_x * u_scale.x + u_offset.x, a_z * u_scale.y + u_offset.y, 0.0, 1.0);
  gl_PointSize = u_size;
  v_color = a_color;
}`;

const FRAGMENT = `
precision mediump float;
varying vec4 v_color;
uniform float u_size;
void main() {
  vec2 d = gl_PointCoord - vec2(0.5);
  float r = length(d) * u_size;          // distance from the centre in pixels
  float edge = 0.5 * u_size;
  float alpha = clamp(edge - r + 0.5, 0.0, 1.0);
  if (alpha <= 0.0 || v_color.a <= 0.0) discard;
  gl_FragColor = vec4(v_color.rgb * v_color.a * alpha, v_color.a * alpha);
}`;

function compile(gl, type, source) {
  const shader = gl.createShader(type);
  gl.shaderSource(shader, source);
  gl.compileShader(shader);
  if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) {
    const log = gl.getShaderInfoLog(shader);
    gl.deleteShader(shader);
    throw new Error(`shader: ${log}`);
  }
  return shader;
}

export const BACKGROUND = [246, 247, 249];

class WebGLRenderer {
  constructor(canvas, gl) {
    this.kind = "webgl";
    this.canvas = canvas;
    this.gl = gl;
    const program = gl.createProgram();
    gl.attachShader(program, compile(gl, gl.VERTEX_SHADER, VERTEX));
    gl.attachShader(program, compile(gl, gl.FRAGMENT_SHADER, FRAGMENT));
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) {
      throw new Error(`program: ${gl.getProgramInfoLog(program)}`);
    }
    this.program = program;
    this.loc = {
      x: gl.getAttribLocation(program, "a_x"),
      z: gl.getAttribLocation(program, "a_z"),
      color: gl.getAttribLocation(program, "a_color"),
      scale: gl.getUniformLocation(program, "u_scale"),
      offset: gl.getUniformLocation(program, "u_offset"),
      size: gl.getUniformLocation(program, "u_size"),
    };
    this.buffers = { x: gl.createBuffer(), z: gl.createBuffer(), color: gl.createBuffer() };
    this.rgba = new Uint8Array(0);
    const range = gl.getParameter(gl.ALIASED_POINT_SIZE_RANGE);
    this.maxPointSize = range ? range[1] : 64;
  }

  draw(scene, view) {
    const { gl, loc, buffers } = this;
    const { width, height } = this.canvas;
    gl.viewport(0, 0, width, height);
    const [r, g, b] = BACKGROUND;
    gl.clearColor(r / 255, g / 255, b / 255, 1);
    gl.clear(gl.COLOR_BUFFER_BIT);
    if (!scene || !scene.n) return;
    const n = scene.n;
    if (this.rgba.length < 4 * n) this.rgba = new Uint8Array(4 * n);
    const rgba = this.rgba, palette = scene.palette, index = scene.index;
    for (let i = 0; i < n; i++) {
      const p = 4 * index[i], o = 4 * i;
      rgba[o] = palette[p]; rgba[o + 1] = palette[p + 1];
      rgba[o + 2] = palette[p + 2]; rgba[o + 3] = palette[p + 3];
    }
    gl.useProgram(this.program);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.ONE, gl.ONE_MINUS_SRC_ALPHA);
    const attribute = (buffer, location, data, size, type, normalized) => {
      gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
      gl.bufferData(gl.ARRAY_BUFFER, data, gl.DYNAMIC_DRAW);
      gl.enableVertexAttribArray(location);
      gl.vertexAttribPointer(location, size, type, normalized, 0, 0);
    };
    attribute(buffers.x, loc.x, scene.x.subarray(0, n), 1, gl.FLOAT, false);
    attribute(buffers.z, loc.z, scene.z.subarray(0, n), 1, gl.FLOAT, false);
    attribute(buffers.color, loc.color, rgba.subarray(0, 4 * n), 4, gl.UNSIGNED_BYTE, true);
    // px = (x - x0) * s  ->  clip = 2 px / W - 1 ; py = (z1 - z) * s -> clip = 1 - 2 py / H
    const sx = (2 * view.scale) / width, sz = (2 * view.scale) / height;
    gl.uniform2f(loc.scale, sx, sz);
    gl.uniform2f(loc.offset, -view.x0 * sx - 1, 1 - view.z1 * sz);
    gl.uniform1f(loc.size, Math.min(this.maxPointSize, Math.max(1.5, scene.pointSize)));
    gl.drawArrays(gl.POINTS, 0, n);
  }
}

const LITTLE_ENDIAN = new Uint8Array(new Uint32Array([1]).buffer)[0] === 1;
const pack = (r, g, b, a) => (LITTLE_ENDIAN
  ? ((a << 24) | (b << 16) | (g << 8) | r) >>> 0
  : ((r << 24) | (g << 16) | (b << 8) | a) >>> 0);

/**
 * The 2D canvas renderer. Discs are written into an ImageData (one pixel mask a disc
 * size), which a software canvas does much faster than filling 10 000 arcs; when the
 * discs would cover too many pixels (few big particles) it fills arc paths instead,
 * grouped by colour.
 */
class Canvas2DRenderer {
  constructor(canvas, ctx) {
    this.kind = "2d";
    this.canvas = canvas;
    this.ctx = ctx;
    this.image = null;
    this.masks = new Map();  // diameter -> Int32Array of (dx, dy) pairs
  }

  draw(scene, view) {
    const { ctx, canvas } = this;
    if (scene && scene.n) {
      const d = Math.max(2, Math.round(scene.pointSize * 0.92));
      if (scene.n * d * d <= 4e6) { this.drawPixels(scene, view, d); return; }
    }
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = `rgb(${BACKGROUND.join(",")})`;
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    if (scene && scene.n) this.drawPaths(scene, view);
  }

  mask(d) {
    let m = this.masks.get(d);
    if (!m) {
      const r = d / 2, pairs = [];
      for (let y = 0; y < d; y++) {
        for (let x = 0; x < d; x++) {
          const dx = x + 0.5 - r, dy = y + 0.5 - r;
          if (dx * dx + dy * dy <= r * r + 0.25) pairs.push(x, y);
        }
      }
      m = Int32Array.from(pairs);
      this.masks.set(d, m);
    }
    return m;
  }

  drawPixels(scene, view, d) {
    const { ctx, canvas } = this;
    const W = canvas.width, H = canvas.height;
    if (!this.image || this.image.width !== W || this.image.height !== H) {
      this.image = ctx.createImageData(W, H);
      this.pixels = new Uint32Array(this.image.data.buffer);
    }
    const px = this.pixels;
    const [br, bg, bb] = BACKGROUND;
    px.fill(pack(br, bg, bb, 255));
    const { n, x, z, index, palette } = scene;
    const entries = palette.length / 4;
    const colour = new Uint32Array(entries), alpha = new Uint8Array(entries);
    for (let e = 0; e < entries; e++) {
      colour[e] = pack(palette[4 * e], palette[4 * e + 1], palette[4 * e + 2], 255);
      alpha[e] = palette[4 * e + 3];
    }
    const mask = this.mask(d), mlen = mask.length;
    const s = view.scale, x0 = view.x0, z1 = view.z1, half = d / 2;
    const bytes = this.image.data;
    for (let i = 0; i < n; i++) {
      const e = index[i], a = alpha[e];
      if (a === 0) continue;
      const ix = Math.round((x[i] - x0) * s - half), iy = Math.round((z1 - z[i]) * s - half);
      if (ix + d <= 0 || iy + d <= 0 || ix >= W || iy >= H) continue;
      const inside = ix >= 0 && iy >= 0 && ix + d <= W && iy + d <= H;
      if (a === 255 && inside) {
        const c = colour[e];
        for (let m = 0; m < mlen; m += 2) px[(iy + mask[m + 1]) * W + ix + mask[m]] = c;
        continue;
      }
      // Translucent (air) or clipped at the edge: per pixel, blended over what is there.
      const r = palette[4 * e], g = palette[4 * e + 1], b = palette[4 * e + 2];
      for (let m = 0; m < mlen; m += 2) {
        const X = ix + mask[m], Y = iy + mask[m + 1];
        if (X < 0 || Y < 0 || X >= W || Y >= H) continue;
        const o = 4 * (Y * W + X);
        bytes[o] = (r * a + bytes[o] * (255 - a)) / 255;
        bytes[o + 1] = (g * a + bytes[o + 1] * (255 - a)) / 255;
        bytes[o + 2] = (b * a + bytes[o + 2] * (255 - a)) / 255;
      }
    }
    ctx.putImageData(this.image, 0, 0);
  }

  drawPaths(scene, view) {
    const { ctx } = this;
    const { n, x, z, index, palette } = scene;
    const entries = palette.length / 4;
    // Particles grouped by colour: one fillStyle change per colour.
    const counts = new Uint32Array(entries + 1);
    for (let i = 0; i < n; i++) counts[index[i] + 1]++;
    for (let e = 0; e < entries; e++) counts[e + 1] += counts[e];
    const order = new Uint32Array(n);
    const fill = counts.slice(0, entries);
    for (let i = 0; i < n; i++) order[fill[index[i]]++] = i;
    const half = Math.max(1.5, scene.pointSize * 0.9) / 2;
    const s = view.scale, x0 = view.x0, z1 = view.z1;
    for (let e = 0; e < entries; e++) {
      const from = counts[e], to = counts[e + 1];
      if (from === to || palette[4 * e + 3] === 0) continue;
      ctx.fillStyle = `rgba(${palette[4 * e]},${palette[4 * e + 1]},${palette[4 * e + 2]},${palette[4 * e + 3] / 255})`;
      ctx.beginPath();
      for (let j = from; j < to; j++) {
        const i = order[j];
        const px = (x[i] - x0) * s, py = (z1 - z[i]) * s;
        ctx.moveTo(px + half, py);
        ctx.arc(px, py, half, 0, 2 * Math.PI);
      }
      ctx.fill();
    }
  }
}

/** True when WebGL runs on a software rasteriser (slower than the 2D canvas there). */
function softwareGl(gl) {
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  const name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
  return /swiftshader|llvmpipe|softpipe|software/i.test(name);
}

/**
 * A renderer for canvas. prefer: "auto" (WebGL on a GPU, else the 2D canvas: software
 * WebGL such as SwiftShader draws points slower than the 2D canvas does), "webgl" (WebGL
 * whenever the browser has it) or "2d". preserveDrawingBuffer keeps the picture readable
 * for screenshots and tests. When WebGL is set up and then not used, the canvas (bound to
 * WebGL for good) is replaced by a fresh one for the 2D context: use renderer.canvas.
 */
export function createRenderer(canvas, prefer = "auto") {
  let reason = prefer === "2d" ? "2D asked for" : "";
  if (prefer !== "2d") {
    let gl = null;
    try {
      gl = canvas.getContext("webgl", {
        antialias: false, alpha: false, preserveDrawingBuffer: true, premultipliedAlpha: true,
      });
    } catch { gl = null; }
    if (gl && prefer === "auto" && softwareGl(gl)) {
      reason = "software WebGL";
    } else if (gl) {
      try {
        return new WebGLRenderer(canvas, gl);
      } catch (err) {
        reason = `WebGL failed: ${err.message}`;
      }
    } else {
      reason = "no WebGL";
    }
    if (gl) {
      gl.getExtension("WEBGL_lose_context")?.loseContext();
      const fresh = canvas.cloneNode(false);
      canvas.replaceWith(fresh);
      canvas = fresh;
    }
  }
  const ctx = canvas.getContext("2d", { alpha: false });
  if (!ctx) throw new Error("this browser has neither WebGL nor a 2D canvas");
  const renderer = new Canvas2DRenderer(canvas, ctx);
  renderer.fallbackReason = reason;
  return renderer;
}
