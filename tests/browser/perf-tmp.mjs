import { launchBrowser } from "./lib.mjs";
const { context, close } = await launchBrowser({ viewport: { width: 1400, height: 1000 } });
const page = context.pages()[0];
page.on("console", (m) => m.type() === "error" && console.log("console", m.text()));
for (const r of ["", "&renderer=2d"]) {
  await page.goto(`http://127.0.0.1:41063/?job=25c1e574c7e03371${r}`);
  await page.waitForFunction(() => { const p = window.mpsViewer.jobView.player; return p.times.length > 5 && p.frames.slice(0, p.times.length).every(Boolean); }, null, { timeout: 60000 });
  const res = await page.evaluate(async () => {
    const p = window.mpsViewer.jobView.player;
    const n = p.times.length;
    const t0 = performance.now();
    const N = 120;
    for (let i = 0; i < N; i++) { p.current = i % n; p.render(); }
    const el = performance.now() - t0;
    // Real playback: count rAF ticks where a new frame was shown.
    p.seek(0); p.el.speed.value = "2";
    let frames = 0, shows = 0; const orig = p.show.bind(p); p.show = (k) => { shows++; orig(k); };
    p.play();
    const start = performance.now();
    await new Promise((r) => { const f = () => { frames++; if (performance.now() - start < 2000) requestAnimationFrame(f); else r(); }; requestAnimationFrame(f); });
    p.pause();
    return { renderer: p.renderer.kind, particles: p.frames[0].n, msPerRender: el / N, rafPerSec: frames / 2, framesShown: shows };
  });
  console.log(JSON.stringify(res));
}
await close();
