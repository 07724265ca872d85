// The viewer's browser test: Debian's chromium (headless, software WebGL), driven by
// playwright-core from viewer/node_modules (no browser download), opens a page that
// `semfuse view` or a report wrote and checks what a user would see:
//   - no console errors and no page errors;
//   - the page says how many points it draws, and that is the map's voxel count as
//     `semfuse info` printed it (EXPECTED_MAP_VOXELS), plus the scan's points;
//   - a screenshot from above is not blank, and its class colours come in the proportions of
//     the map's top voxels (decoded here from the data file, independently of the page);
//   - a class toggle hides that class, the confidence colouring replaces the class colours;
//   - a missing or corrupt data file gives a clear message instead of a blank page.
// Usage: node check_viewer.cjs VIEWER_DIR EXPECTED_MAP_VOXELS
// With SEMFUSE_VIEWER_SHOTS=DIR it also saves the page (viewer.png) and the view from above.
// Prints one line per check and "viewer checks passed"; exits non-zero on a failure.
'use strict';
const fs = require('fs');
const os = require('os');
const path = require('path');
const vm = require('vm');
const zlib = require('zlib');
const { chromium } = require(path.join(__dirname, '..', '..', 'viewer', 'node_modules', 'playwright-core'));

const [dir, expectedArg] = process.argv.slice(2);
if (!dir || expectedArg === undefined) {
  console.error('usage: node check_viewer.cjs VIEWER_DIR EXPECTED_MAP_VOXELS');
  process.exit(2);
}
const expectedVoxels = Number(expectedArg);
let failures = 0;
function check(ok, what) {
  console.log((ok ? 'ok   ' : 'FAIL ') + what);
  if (!ok) failures++;
}

// ---- the data files, read as the page reads them ----------------------------------------------

function loadDataFile(file) {
  const out = {};
  vm.runInNewContext(fs.readFileSync(file, 'utf8'), {
    semfuseScene: (s) => { out.scene = s; },
    semfuseData: (name, meta, b64) => {
      const bytes = Buffer.from(b64, 'base64');
      const n = meta.count;
      out.layer = {
        meta, count: n,
        q: new Int16Array(bytes.buffer, bytes.byteOffset, n * 3),
        labels: bytes.subarray(n * 6, n * 7),
      };
    },
  });
  return out;
}

/// Shares of the classes of the top voxel of every (x, y) column: what a view from above shows.
function topShares(layer) {
  const top = new Map();
  for (let i = 0; i < layer.count; i++) {
    const key = layer.q[3 * i] * 65536 + layer.q[3 * i + 1];
    const z = layer.q[3 * i + 2];
    const t = top.get(key);
    if (t === undefined || z > t[0]) top.set(key, [z, layer.labels[i]]);
  }
  const counts = {};
  for (const [, [, label]] of top) counts[label] = (counts[label] || 0) + 1;
  const shares = {};
  for (const k of Object.keys(counts)) shares[k] = counts[k] / top.size;
  return shares;
}

// ---- PNG decoding (8-bit RGB or RGBA, as chromium writes screenshots) ----------------------------

function decodePng(buf) {
  let pos = 8, width = 0, height = 0, colourType = 0;
  const idat = [];
  while (pos < buf.length) {
    const len = buf.readUInt32BE(pos), type = buf.toString('ascii', pos + 4, pos + 8);
    const data = buf.subarray(pos + 8, pos + 8 + len);
    if (type === 'IHDR') {
      width = data.readUInt32BE(0); height = data.readUInt32BE(4);
      if (data[8] !== 8) throw new Error('PNG bit depth ' + data[8]);
      colourType = data[9];
    } else if (type === 'IDAT') idat.push(data);
    pos += 12 + len;
  }
  const channels = colourType === 6 ? 4 : colourType === 2 ? 3 : 0;
  if (!channels) throw new Error('PNG colour type ' + colourType);
  const raw = zlib.inflateSync(Buffer.concat(idat));
  const stride = width * channels, out = Buffer.alloc(width * height * 3);
  let prev = Buffer.alloc(stride);
  for (let y = 0; y < height; y++) {
    const filter = raw[y * (stride + 1)];
    const line = Buffer.from(raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1)));
    for (let i = 0; i < stride; i++) {
      const a = i >= channels ? line[i - channels] : 0, b = prev[i], c = i >= channels ? prev[i - channels] : 0;
      let p = 0;
      if (filter === 1) p = a;
      else if (filter === 2) p = b;
      else if (filter === 3) p = (a + b) >> 1;
      else if (filter === 4) {
        const pa = Math.abs(b - c), pb = Math.abs(a - c), pc = Math.abs(a + b - 2 * c);
        p = pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
      }
      line[i] = (line[i] + p) & 255;
    }
    for (let x = 0; x < width; x++) for (let k = 0; k < 3; k++) out[(y * width + x) * 3 + k] = line[x * channels + k];
    prev = line;
  }
  return { width, height, rgb: out };
}

/// Pixel shares by class colour (within 3 of each channel) among the non-black pixels.
function pixelShares(png, classes) {
  const counts = {};
  let lit = 0, matched = 0;
  for (let i = 0; i < png.width * png.height; i++) {
    const r = png.rgb[3 * i], g = png.rgb[3 * i + 1], b = png.rgb[3 * i + 2];
    if (r + g + b === 0) continue;
    lit++;
    for (let c = 0; c < classes.length; c++) {
      const k = classes[c].color;
      if (Math.abs(r - k[0]) <= 3 && Math.abs(g - k[1]) <= 3 && Math.abs(b - k[2]) <= 3) {
        counts[c] = (counts[c] || 0) + 1;
        matched++;
        break;
      }
    }
  }
  const shares = {};
  for (const k of Object.keys(counts)) shares[k] = counts[k] / Math.max(matched, 1);
  return { shares, lit: lit / (png.width * png.height), matched: matched / Math.max(lit, 1) };
}

// ---- the browser ---------------------------------------------------------------------------------

async function openPage(browser, file, query) {
  const page = await browser.newPage({ viewport: { width: 1200, height: 900 } });
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.goto('file://' + path.resolve(file) + (query || ''));
  await page.waitForFunction(() => document.body.dataset.ready === '1' || document.body.dataset.error, null, { timeout: 120000 });
  return { page, errors };
}

async function main() {
  const scene = loadDataFile(path.join(dir, 'data', 'scene.js')).scene;
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    args: ['--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--no-sandbox', '--allow-file-access-from-files'],
  });
  try {
    // The page as it opens: the map and the last scan.
    {
      const { page, errors } = await openPage(browser, path.join(dir, 'index.html'));
      const body = await page.evaluate(() => ({ ...document.body.dataset }));
      check(!body.error, 'the page draws (' + (body.error || 'no error message') + ')');
      check(errors.length === 0, 'no console errors' + (errors.length ? ': ' + errors.join(' | ') : ''));
      const scanCount = scene.scans.length ? scene.scans[scene.scans.length - 1].count : 0;
      const expected = (scene.map ? expectedVoxels : 0) + scanCount;
      check(Number(body.pointsDrawn) === expected,
            'points drawn ' + body.pointsDrawn + ' = ' + (scene.map ? expectedVoxels + ' map voxels (semfuse info) + ' : '') + scanCount + ' scan points');
      if (process.env.SEMFUSE_VIEWER_SHOTS) await page.screenshot({ path: path.join(process.env.SEMFUSE_VIEWER_SHOTS, 'viewer.png') });
      console.log('      drawn ' + body.drawMs + ' ms after the page started loading; status: ' +
                  (await page.textContent('#sf-status')));
      if (scene.scans.length > 1) {
        await page.fill('#sf-scan', '0');
        await page.dispatchEvent('#sf-scan', 'input');
        await page.waitForFunction((n) => Number(document.body.dataset.pointsDrawn) === n,
                                   (scene.map ? expectedVoxels : 0) + scene.scans[0].count, { timeout: 60000 });
        check(true, 'the slider shows scan 1 of ' + scene.scans.length + ': ' + (await page.textContent('#sf-scan-label')));
      }
      await page.close();
    }
    if (scene.map) {
      // From above, the map alone: colours in the proportions of the map's top voxels.
      const map = loadDataFile(path.join(dir, scene.map.file)).layer;
      check(map.count === expectedVoxels, 'the map data file holds ' + map.count + ' voxels');
      const { page, errors } = await openPage(browser, path.join(dir, 'index.html'), '?view=top&scan=none');
      check(errors.length === 0, 'no console errors from above' + (errors.length ? ': ' + errors.join(' | ') : ''));
      const canvas = await page.$('canvas');
      const png = await canvas.screenshot();
      if (process.env.SEMFUSE_VIEWER_SHOTS) fs.writeFileSync(path.join(process.env.SEMFUSE_VIEWER_SHOTS, 'viewer_top.png'), png);
      const shot = decodePng(png);
      const seen = pixelShares(shot, scene.classes);
      check(seen.lit > 0.05, 'the screenshot is not blank: ' + (100 * seen.lit).toFixed(1) + ' % of its pixels are lit');
      check(seen.matched > 0.95, (100 * seen.matched).toFixed(1) + ' % of the lit pixels have a class colour');
      const want = topShares(map);
      let worst = 0;
      const rows = [];
      for (let c = 0; c < scene.classes.length; c++) {
        const w = want[c] || 0, s = seen.shares[c] || 0;
        if (w < 0.005 && s < 0.005) continue;
        worst = Math.max(worst, Math.abs(w - s));
        rows.push(scene.classes[c].name + ' ' + (100 * s).toFixed(1) + '/' + (100 * w).toFixed(1));
      }
      console.log('      class shares, screenshot/map top voxels %: ' + rows.join(', '));
      check(worst <= 0.03, 'the class colours come in the map\'s proportions (largest difference ' + (100 * worst).toFixed(1) + ' points, at most 3)');

      // The toggle of the largest class hides it; colouring by confidence replaces the classes.
      let largest = 0;
      for (const k of Object.keys(want)) if ((want[k] || 0) > (want[largest] || 0)) largest = Number(k);
      await page.click('input[data-class-id="' + largest + '"]');
      const hidden = pixelShares(decodePng(await canvas.screenshot()), scene.classes);
      check(!(hidden.shares[largest] > 0), 'unticking ' + scene.classes[largest].name + ' hides it (' +
            (100 * (hidden.shares[largest] || 0)).toFixed(1) + ' % left)');
      await page.click('input[data-class-id="' + largest + '"]');
      await page.selectOption('#sf-colour', 'confidence');
      const confidence = pixelShares(decodePng(await canvas.screenshot()), scene.classes);
      check(confidence.matched < 0.5, 'colouring by confidence: ' + (100 * confidence.matched).toFixed(1) + ' % of the pixels keep a class colour');
      await page.close();
    }

    // A missing and a corrupt data file: a message, not a blank page.
    const first = scene.map || scene.scans[scene.scans.length - 1];
    for (const damage of ['missing', 'corrupt']) {
      const copy = fs.mkdtempSync(path.join(os.tmpdir(), 'semfuse-viewer-'));
      fs.cpSync(dir, copy, { recursive: true });
      const file = path.join(copy, first.file);
      if (damage === 'missing') fs.rmSync(file);
      else fs.writeFileSync(file, fs.readFileSync(file).subarray(0, 1000));
      const { page } = await openPage(browser, path.join(copy, 'index.html'));
      const message = await page.evaluate(() => document.body.dataset.error || '');
      const visible = await page.isVisible('#sf-error');
      check(visible && message.includes(path.basename(first.file)) && message.includes(damage),
            'a ' + damage + ' ' + first.file + ' is said: "' + message + '"');
      await page.close();
      fs.rmSync(copy, { recursive: true, force: true });
    }
  } finally {
    await browser.close();
  }
  if (failures) {
    console.log(failures + ' viewer checks FAILED');
    process.exit(1);
  }
  console.log('viewer checks passed');
}

main().catch((e) => { console.error('viewer check failed: ' + (e.stack || e)); process.exit(1); });
