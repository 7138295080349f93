// Opens a report in headless Chromium (WebGL through SwiftShader: no GPU here) from a file:// URL
// with the network cut off, and checks that the page drew: the pair graph, each plot and the 3D
// canvas differ from the same page opened with #nodata (its data hidden), the 3D view changes when
// the mesh is chosen, and the console shows no error.
// Usage: node report_page_test.mjs REPORT.html OUT_DIR [CHROMIUM]
import { chromium } from "playwright-core";
import { mkdirSync, writeFileSync } from "node:fs";
import { pathToFileURL } from "node:url";

const [report, outDir, executable = "/usr/bin/chromium"] = process.argv.slice(2);
if (!report || !outDir) {
  console.error("usage: node report_page_test.mjs REPORT.html OUT_DIR [CHROMIUM]");
  process.exit(2);
}
mkdirSync(outDir, { recursive: true });
const url = pathToFileURL(report).href;
const failures = [];
const fail = (message) => failures.push(message);

const browser = await chromium.launch({
  executablePath: executable,
  args: ["--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--ignore-gpu-blocklist"],
});
const context = await browser.newContext({ viewport: { width: 1280, height: 900 }, offline: true });
// Anything but the page itself would be a fetch the report must not need.
await context.route("**/*", (route) => {
  const target = route.request().url();
  if (target.startsWith("file:")) return route.continue();
  fail(`the page asked the network for ${target}`);
  return route.abort();
});

// The regions compared: the pair graph, every plot, the 3D canvas.
const regions = ["#pair-graph", "svg.plot", "#s2m-view canvas"];

async function open(address) {
  const page = await context.newPage();
  page.on("console", (m) => {
    if (m.type() === "error") fail(`console error at ${address}: ${m.text()}`);
  });
  page.on("pageerror", (e) => fail(`script error at ${address}: ${e.message}`));
  await page.goto(address, { waitUntil: "load" });
  await page.waitForSelector("body[data-view-ready='1']", { timeout: 30000 });
  return page;
}

async function shots(page, tag) {
  const out = {};
  for (const selector of regions) {
    const all = await page.locator(selector).all();
    if (all.length === 0) fail(`${tag}: no ${selector} on the page`);
    out[selector] = [];
    for (let i = 0; i < all.length; i++) {
      await all[i].scrollIntoViewIfNeeded();
      const png = await all[i].screenshot();
      out[selector].push(png);
      writeFileSync(`${outDir}/${tag}-${selector.replace(/[^a-z0-9]+/gi, "_")}-${i}.png`, png);
    }
  }
  return out;
}

// Share of pixels that differ between two PNGs of one size, measured in a blank page's canvas.
async function difference(page, a, b) {
  return page.evaluate(
    async ([x, y]) => {
      const load = (src) =>
        new Promise((resolve, reject) => {
          const img = new Image();
          img.onload = () => resolve(img);
          img.onerror = reject;
          img.src = "data:image/png;base64," + src;
        });
      const [p, q] = await Promise.all([load(x), load(y)]);
      if (p.width !== q.width || p.height !== q.height) return 1;
      const pixels = (img) => {
        const c = document.createElement("canvas");
        c.width = img.width;
        c.height = img.height;
        const g = c.getContext("2d");
        g.drawImage(img, 0, 0);
        return g.getImageData(0, 0, img.width, img.height).data;
      };
      const u = pixels(p), v = pixels(q);
      let differ = 0;
      for (let i = 0; i < u.length; i += 4) {
        if (Math.abs(u[i] - v[i]) + Math.abs(u[i + 1] - v[i + 1]) + Math.abs(u[i + 2] - v[i + 2]) > 24) differ++;
      }
      return differ / (u.length / 4);
    },
    [a.toString("base64"), b.toString("base64")],
  );
}

const page = await open(url);
await page.screenshot({ path: `${outDir}/page.png`, fullPage: true });
const drawn = await shots(page, "data");
const hiddenPage = await open(url + "#nodata");
const hidden = await shots(hiddenPage, "nodata");
const blank = await context.newPage();
const summary = [];
for (const selector of regions) {
  const n = Math.min(drawn[selector].length, hidden[selector].length);
  for (let i = 0; i < n; i++) {
    const share = await difference(blank, drawn[selector][i], hidden[selector][i]);
    summary.push(`${selector}[${i}] ${(100 * share).toFixed(1)} %`);
    if (!(share > 0.01)) fail(`${selector}[${i}] looks the same with and without its data (${(100 * share).toFixed(2)} % of pixels differ)`);
  }
}

// The mesh view draws something else than the heat map.
const canvas = page.locator("#s2m-view canvas");
const heat = await canvas.screenshot();
await page.click("button[data-view='mesh']");
const mesh = await canvas.screenshot();
writeFileSync(`${outDir}/mesh-view.png`, mesh);
const meshShare = await difference(blank, heat, mesh);
summary.push(`mesh against heat map ${(100 * meshShare).toFixed(1)} %`);
if (!(meshShare > 0.01)) fail("choosing the mesh did not change the 3D view");
// Coloured by its distance to the data, when the mesh carries it.
if ((await page.locator("button[data-view='quality']").count()) > 0) {
  await page.click("button[data-view='quality']");
  const quality = await canvas.screenshot();
  writeFileSync(`${outDir}/quality-view.png`, quality);
  const qualityShare = await difference(blank, mesh, quality);
  summary.push(`mesh quality against plain mesh ${(100 * qualityShare).toFixed(1)} %`);
  if (!(qualityShare > 0.01)) fail("colouring the mesh by its quality did not change the 3D view");
}

await browser.close();
console.log("pixels differing from the page without data: " + summary.join(", "));
if (failures.length > 0) {
  for (const f of failures) console.error("FAIL: " + f);
  process.exit(1);
}
console.log("report page: the graph, every plot and the 3D view drew; no console error; no network request");
