import { launchBrowser } from "/work/main/tests/browser/lib.mjs";
const { context, close } = await launchBrowser({ viewport: { width: 400, height: 800 } });
const page = context.pages()[0];
page.on("console", (m) => m.type() === "error" && console.log("console", m.text()));
await page.goto(process.argv[2]);
await page.waitForTimeout(2000);
await page.screenshot({ path: "/tmp/narrow.png", fullPage: true });
await close();
