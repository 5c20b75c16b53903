// colour.js: colour maps, the fields a particle can be coloured by, and the colouring of
// a frame into a palette index per particle (shared by the WebGL and 2D renderers).

import { KIND, FLAG_FREE_SURFACE } from "./frames.js";

/** Levels of a continuous colour map in the palette. */
export const LEVELS = 128;

// Colour maps as evenly spaced stops (perceptually uniform maps of matplotlib, sampled).
const MAPS = {
  viridis: ["#440154", "#482878", "#3e4989", "#31688e", "#26828e", "#1f9e89", "#35b779", "#6ece58", "#fde725"],
  plasma: ["#0d0887", "#4b03a1", "#7d03a8", "#a82296", "#cb4679", "#e56b5d", "#f89441", "#fdc328", "#f0f921"],
  cividis: ["#00204d", "#00336f", "#39486b", "#575d6d", "#707173", "#8a8779", "#a69d75", "#c4b56c", "#e4cf5b", "#ffea46"],
};

function hexToRgb(hex) {
  const v = parseInt(hex.slice(1), 16);
  return [(v >> 16) & 255, (v >> 8) & 255, v & 255];
}

/** RGB of map at s in [0, 1]. */
export function sampleMap(name, s) {
  const stops = MAPS[name];
  const f = Math.min(1, Math.max(0, s)) * (stops.length - 1);
  const i = Math.min(stops.length - 2, Math.floor(f));
  const a = hexToRgb(stops[i]), b = hexToRgb(stops[i + 1]);
  const r = f - i;
  return [0, 1, 2].map((c) => Math.round(a[c] + (b[c] - a[c]) * r));
}

/** CSS linear-gradient of a map, for the colour bar. */
export function cssGradient(name) {
  return `linear-gradient(to right, ${MAPS[name].join(", ")})`;
}

// Categorical colours (RGBA). Walls and dummies look the same in every field.
export const CATEGORY = {
  wall: { label: "wall", rgba: [128, 132, 140, 255] },
  dummy: { label: "dummy (outer wall)", rgba: [72, 76, 84, 255] },
  water: { label: "water", rgba: [36, 112, 204, 255] },
  air: { label: "air", rgba: [150, 200, 230, 110] },
  surface: { label: "free surface (p = 0)", rgba: [232, 89, 12, 255] },
  interior: { label: "water, inside", rgba: [120, 165, 220, 255] },
  airSurface: { label: "air, free surface", rgba: [245, 170, 120, 150] },
  airFaint: { label: "air", rgba: [170, 195, 215, 80] },
};

const AIR_ALPHA = 90;  // air particles in a continuous field, drawn faint

/**
 * The fields offered in the colour-by menu. A continuous field has value(frame, i)
 * and a colour map; a categorical one a category function and the legend it shows.
 */
export const FIELDS = {
  pressure: {
    label: "Pressure", unit: "Pa", map: "viridis", kind: "continuous", floorZero: true,
    value: (f, i) => f.p[i],
  },
  speed: {
    label: "Speed |u|", unit: "m/s", map: "plasma", kind: "continuous", floorZero: true,
    value: (f, i) => Math.hypot(f.u[i], f.w[i]),
  },
  phase: {
    label: "Phase", kind: "categorical",
    legend: ["water", "air", "wall", "dummy"],
    category: (f, i) => ["water", "air", "wall", "dummy"][f.kind[i]],
  },
  surface: {
    label: "Free surface", kind: "categorical",
    legend: ["surface", "interior", "airSurface", "airFaint", "wall", "dummy"],
    category: (f, i) => {
      const k = f.kind[i];
      const s = (f.flags[i] & FLAG_FREE_SURFACE) !== 0;
      if (k === KIND.WATER) return s ? "surface" : "interior";
      if (k === KIND.AIR) return s ? "airSurface" : "airFaint";
      return k === KIND.WALL ? "wall" : "dummy";
    },
  },
  eddy: {
    label: "Eddy viscosity \u03bd\u209c", unit: "m\u00b2/s", map: "cividis", kind: "continuous",
    floorZero: true, needs: "nu_t",
    value: (f, i) => f.nu_t[i],
  },
};

/**
 * The range [lo, hi] of a continuous field over a frame's fluid particles, robust to a
 * few spikes: hi is the 99.5th percentile (MPS pressure has isolated spikes).
 */
export function fieldRange(field, frame) {
  const values = [];
  for (let i = 0; i < frame.n; i++) {
    const k = frame.kind[i];
    if (k !== KIND.WATER && k !== KIND.AIR) continue;
    const v = field.value(frame, i);
    if (Number.isFinite(v)) values.push(v);
  }
  if (!values.length) return [0, 1];
  const sorted = Float64Array.from(values).sort();
  let lo = sorted[0];
  let hi = sorted[Math.min(sorted.length - 1, Math.floor(0.995 * (sorted.length - 1)))];
  if (field.floorZero && lo > 0) lo = 0;  // a scale from zero, unless values go below it
  if (!(hi > lo)) hi = lo + (Math.abs(lo) > 0 ? Math.abs(lo) * 0.1 : 1);
  return [lo, hi];
}

/**
 * Builds the palette of a field: LEVELS map colours, LEVELS faint ones (air), then the
 * categories. Returns {palette: Uint8Array RGBA, categoryIndex: {name: index}}.
 */
export function buildPalette(field, { showAir = true } = {}) {
  const names = Object.keys(CATEGORY);
  const size = 2 * LEVELS + names.length;
  const palette = new Uint8Array(4 * size);
  if (field.kind === "continuous") {
    for (let l = 0; l < LEVELS; l++) {
      const [r, g, b] = sampleMap(field.map, l / (LEVELS - 1));
      palette.set([r, g, b, 255], 4 * l);
      palette.set([r, g, b, showAir ? AIR_ALPHA : 0], 4 * (LEVELS + l));
    }
  }
  const categoryIndex = {};
  names.forEach((name, j) => {
    const rgba = CATEGORY[name].rgba.slice();
    if (!showAir && (name === "air" || name === "airSurface" || name === "airFaint")) rgba[3] = 0;
    palette.set(rgba, 4 * (2 * LEVELS + j));
    categoryIndex[name] = 2 * LEVELS + j;
  });
  return { palette, categoryIndex, size };
}

/**
 * Palette index of every particle of frame for field (range [lo, hi] for continuous
 * fields). out is reused when it is large enough.
 */
export function colourize(frame, field, range, paletteInfo, out) {
  const n = frame.n;
  const index = out && out.length >= n ? out : new Uint16Array(n);
  const cat = paletteInfo.categoryIndex;
  if (field.kind === "continuous") {
    const [lo, hi] = range;
    const scale = (LEVELS - 1) / (hi - lo);
    const wall = cat.wall, dummy = cat.dummy;
    for (let i = 0; i < n; i++) {
      const k = frame.kind[i];
      if (k === KIND.WALL) { index[i] = wall; continue; }
      if (k === KIND.DUMMY) { index[i] = dummy; continue; }
      const v = field.value(frame, i);
      let l = Number.isFinite(v) ? Math.round((v - lo) * scale) : 0;
      l = l < 0 ? 0 : l > LEVELS - 1 ? LEVELS - 1 : l;
      index[i] = k === KIND.AIR ? LEVELS + l : l;
    }
  } else {
    for (let i = 0; i < n; i++) index[i] = cat[field.category(frame, i)];
  }
  return index;
}
