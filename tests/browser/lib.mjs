// lib.mjs: helpers of the browser tests: start a real mps-server on a free loopback port
// with a temporary data dir, launch headless Debian chromium through playwright-core,
// talk to the API, and decode PNG screenshots to read pixels.

import { spawn } from "node:child_process";
import { mkdtempSync, rmSync, existsSync } from "node:fs";
import { tmpdir } from "node:os";
import { join, resolve, dirname } from "node:path";
import { fileURLToPath } from "node:url";
import { inflateSync } from "node:zlib";
import net from "node:net";

const here = dirname(fileURLToPath(import.meta.url));
export const repoRoot = resolve(here, "..", "..");
export const webDir = process.env.MPS_WEB_DIR || join(repoRoot, "web");
export const serverBin = resolve(here, process.env.MPS_SERVER_BIN || join("..", "..", "build", "bin", "mps-server"));
export const chromiumPath = process.env.CHROMIUM || "/usr/bin/chromium";

/** The small dam break of the tests: about 600 particles, runs in about a second. */
export const SMALL_PARAMS = { particle_spacing: 0.0146, time: { end: 0.3 } };

/** A port the OS reports free (bound to 0 and released). */
export function freePort() {
  return new Promise((res, rej) => {
    const srv = net.createServer();
    srv.unref();
    srv.on("error", rej);
    srv.listen(0, "127.0.0.1", () => {
      const { port } = srv.address();
      srv.close(() => res(port));
    });
  });
}

/**
 * Starts mps-server; resolves {url, stop, crashAndRestart, dataDir, log()} once it prints
 * its "listening on http://HOST:PORT" line. stop() ends it (SIGTERM) and removes the data
 * dir; crashAndRestart() kills it (SIGKILL) and starts a new one on the same data dir.
 */
export async function startServer({ workers = 2, extraArgs = [], dataDir = null } = {}) {
  if (!existsSync(serverBin)) throw new Error(`mps-server not found at ${serverBin} (set MPS_SERVER_BIN)`);
  dataDir = dataDir || mkdtempSync(join(tmpdir(), "mps-browser-"));
  const port = await freePort();
  const args = ["--host", "127.0.0.1", "--port", String(port), "--data", dataDir,
    "--web", webDir, "--workers", String(workers), ...extraArgs];
  const child = spawn(serverBin, args, { stdio: ["ignore", "pipe", "pipe"] });
  let output = "";
  const url = await new Promise((res, rej) => {
    const timer = setTimeout(() => rej(new Error(`mps-server did not start in 20 s:\n${output}`)), 20000);
    const onData = (chunk) => {
      output += chunk;
      const m = /listening on (http:\/\/[^\s]+)/.exec(output);
      if (m) { clearTimeout(timer); res(m[1].replace(/\/$/, "")); }
    };
    child.stdout.on("data", onData);
    child.stderr.on("data", onData);
    child.on("exit", (code) => { clearTimeout(timer); rej(new Error(`mps-server exited (${code}):\n${output}`)); });
  });
  child.removeAllListeners("exit");
  const stop = async () => {
    if (child.exitCode === null) {
      const exited = new Promise((r) => child.once("exit", r));
      child.kill("SIGTERM");
      const timer = setTimeout(() => child.kill("SIGKILL"), 5000);
      await exited;
      clearTimeout(timer);
    }
    rmSync(dataDir, { recursive: true, force: true });
  };
  const crashAndRestart = async () => {
    const exited = new Promise((r) => child.once("exit", r));
    child.kill("SIGKILL");
    await exited;
    return startServer({ workers, extraArgs, dataDir });
  };
  return { url, stop, crashAndRestart, dataDir, log: () => output };
}

/**
 * Launches headless chromium with a fresh profile (playwright's persistent context is how
 * a --user-data-dir is given); close() also removes the profile. Pages come from context.
 */
export async function launchBrowser({ viewport = { width: 1280, height: 900 } } = {}) {
  const { chromium } = await import("playwright-core");
  const profile = mkdtempSync(join(tmpdir(), "mps-chromium-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: chromiumPath,
    headless: true,
    viewport,
    deviceScaleFactor: 1,
    args: [
      "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
      "--disable-background-networking", "--disable-component-update", "--disable-sync",
    ],
  });
  const close = async () => {
    await context.close().catch(() => {});
    rmSync(profile, { recursive: true, force: true });
  };
  return { context, close };
}

/** JSON request to the API. */
export async function apiJson(base, path, { method = "GET", body } = {}) {
  const res = await fetch(base + path, {
    method,
    headers: body === undefined ? {} : { "Content-Type": "application/json" },
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  const text = await res.text();
  return { status: res.status, body: text ? JSON.parse(text) : null };
}

/** Polls GET /api/jobs/{id} until the job is finished (or timeout). */
export async function waitForJob(base, id, timeoutMs = 60000) {
  const until = Date.now() + timeoutMs;
  for (;;) {
    const { body } = await apiJson(base, `/api/jobs/${id}`);
    if (!["queued", "running"].includes(body.status)) return body;
    if (Date.now() > until) throw new Error(`job ${id} still ${body.status} after ${timeoutMs} ms`);
    await new Promise((r) => setTimeout(r, 200));
  }
}

/** Decodes an 8-bit RGB / RGBA, non-interlaced PNG (what chromium screenshots are). */
export function decodePng(buf) {
  const sig = [137, 80, 78, 71, 13, 10, 26, 10];
  if (!sig.every((b, i) => buf[i] === b)) throw new Error("not a PNG");
  let pos = 8, width = 0, height = 0, colourType = 0, depth = 0, interlace = 0;
  const idat = [];
  while (pos < buf.length) {
    const len = buf.readUInt32BE(pos);
    const type = buf.toString("ascii", pos + 4, pos + 8);
    const data = buf.subarray(pos + 8, pos + 8 + len);
    if (type === "IHDR") {
      width = data.readUInt32BE(0); height = data.readUInt32BE(4);
      depth = data[8]; colourType = data[9]; interlace = data[12];
    } else if (type === "IDAT") idat.push(data);
    else if (type === "IEND") break;
    pos += 12 + len;
  }
  if (depth !== 8 || (colourType !== 2 && colourType !== 6) || interlace) {
    throw new Error(`unsupported PNG: depth ${depth}, colour type ${colourType}, interlace ${interlace}`);
  }
  const bpp = colourType === 6 ? 4 : 3;
  const raw = inflateSync(Buffer.concat(idat));
  const stride = width * bpp;
  const out = Buffer.alloc(width * height * 4);
  let prev = Buffer.alloc(stride);
  for (let y = 0; y < height; y++) {
    const filter = raw[y * (stride + 1)];
    const line = Buffer.from(raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1)));
    for (let i = 0; i < stride; i++) {
      const a = i >= bpp ? line[i - bpp] : 0, b = prev[i], c = i >= bpp ? prev[i - bpp] : 0;
      let v = line[i];
      if (filter === 1) v += a;
      else if (filter === 2) v += b;
      else if (filter === 3) v += (a + b) >> 1;
      else if (filter === 4) {
        const p = a + b - c, pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
        v += pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
      }
      line[i] = v & 255;
    }
    for (let x = 0; x < width; x++) {
      out[4 * (y * width + x)] = line[x * bpp];
      out[4 * (y * width + x) + 1] = line[x * bpp + 1];
      out[4 * (y * width + x) + 2] = line[x * bpp + 2];
      out[4 * (y * width + x) + 3] = bpp === 4 ? line[x * bpp + 3] : 255;
    }
    prev = line;
  }
  return { width, height, data: out, at: (x, y) => {
    const i = 4 * (Math.round(y) * width + Math.round(x));
    return [out[i], out[i + 1], out[i + 2], out[i + 3]];
  } };
}

/** Pixels of a rectangle that differ from colour bg by more than tol (sum of |dRGB|). */
export function countDiffering(img, { x0, y0, x1, y1 }, bg, tol = 24) {
  let n = 0, total = 0;
  for (let y = Math.max(0, Math.floor(y0)); y < Math.min(img.height, Math.ceil(y1)); y++) {
    for (let x = Math.max(0, Math.floor(x0)); x < Math.min(img.width, Math.ceil(x1)); x++) {
      const i = 4 * (y * img.width + x);
      const d = Math.abs(img.data[i] - bg[0]) + Math.abs(img.data[i + 1] - bg[1]) + Math.abs(img.data[i + 2] - bg[2]);
      if (d > tol) n++;
      total++;
    }
  }
  return { n, total, fraction: total ? n / total : 0 };
}
