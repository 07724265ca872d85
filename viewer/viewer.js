// semfuse's 3D viewer: the semantic map and the fused clouds of a run, drawn with three.js.
//
// Written into every page `semfuse view` and the reports write. It must work from file://,
// where a browser refuses fetch() and module scripts, so everything is a classic script: this
// file, three.min.js, and the data files, each a call semfuseScene({...}) or
// semfuseData(name, {...}, "BASE64") around a compact binary layer (docs/viewer.md):
//   int16 x N*3   positions, quantised: p = origin + scale * q
//   uint8 x N     labels (class ids; 255 = unknown)
//   uint8 x N     confidence of the label, 0..255 for 0..1
// The page says how many points it draws (the status line, and body[data-points-drawn]),
// sets body[data-ready] once the first frame with all of them is drawn, and shows a clear
// message (body[data-error]) for a data file that is missing or corrupt.
(function () {
  'use strict';

  const state = {
    scene: null,       // the semfuseScene() description
    layers: {},        // name -> decoded layer
    pending: {},       // data file name -> callbacks waiting for it
    renderer: null, camera: null, world: null, material: null, paletteTexture: null,
    mapPoints: null, scanPoints: null, frusta: null, trajectoryDone: null,
    mapLayer: null, colourBy: 'class', scan: -1,
  };

  function $(id) { return document.getElementById(id); }

  function fail(message) {
    document.body.dataset.error = message;
    const box = $('sf-error');
    box.textContent = message;
    box.style.display = 'block';
    $('sf-status').textContent = 'error';
  }

  // A data file that did not parse (a truncated download, a hand edit) ends up here.
  window.addEventListener('error', function (e) {
    const file = (e.filename || '').split('/').pop();
    fail((file ? 'data file ' + file + ' is corrupt: ' : '') + e.message);
  });

  function loadScript(file, onError) {
    const s = document.createElement('script');
    s.src = file;
    s.onerror = function () { onError('data file ' + file + ' is missing (or unreadable): the viewer cannot draw it'); };
    document.body.appendChild(s);
  }

  // ---- data files --------------------------------------------------------------------------

  window.semfuseScene = function (scene) { state.scene = scene; };

  window.semfuseData = function (name, meta, b64) {
    let bytes;
    try {
      const text = atob(b64);
      bytes = new Uint8Array(text.length);
      for (let i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    } catch (err) {
      fail('data file ' + meta.file + ' is corrupt: its base64 does not decode (' + err.message + ')');
      return;
    }
    const n = meta.count;
    if (!Number.isInteger(n) || n < 0 || bytes.length !== n * 8) {
      fail('data file ' + meta.file + ' is corrupt: ' + bytes.length + ' bytes for ' + n + ' points (expected ' + n * 8 + ')');
      return;
    }
    const layer = {
      name: name, meta: meta, count: n,
      positions: new Int16Array(bytes.buffer, 0, n * 3),
      labels: new Uint8Array(bytes.buffer, n * 6, n),
      confidence: new Uint8Array(bytes.buffer, n * 7, n),
    };
    state.layers[name] = layer;
    const waiting = state.pending[name] || [];
    delete state.pending[name];
    waiting.forEach(function (f) { f(layer); });
  };

  function withLayer(entry, then) {
    if (state.layers[entry.name]) { then(state.layers[entry.name]); return; }
    const first = !state.pending[entry.name];
    (state.pending[entry.name] = state.pending[entry.name] || []).push(then);
    if (first) loadScript(entry.file, fail);
  }

  // ---- drawing -----------------------------------------------------------------------------

  const vertexShader = [
    'attribute float label;',
    'attribute float confidence;',
    'uniform vec3 origin;',
    'uniform float scale;',
    'uniform float pointSize;',   // metres
    'uniform float pixelsPerMetre;', // at unit distance (perspective) or everywhere (orthographic)
    'uniform float orthographic;',
    'uniform float colourByConfidence;',
    'uniform sampler2D palette;', // 256 x 1: rgb = class colour, a = shown
    'varying vec3 vColour;',
    'vec3 ramp(float t) {',       // dark blue (0) .. yellow (1), a viridis-like ramp
    '  return clamp(vec3(-0.35 + 1.6 * t, 0.05 + 0.85 * t, 0.45 + 0.5 * t - 0.9 * t * t), 0.0, 1.0);',
    '}',
    'void main() {',
    '  vec4 entry = texture2D(palette, vec2((label + 0.5) / 256.0, 0.5));',
    '  vec3 p = origin + scale * position;',
    '  vec4 mv = modelViewMatrix * vec4(p, 1.0);',
    '  gl_Position = projectionMatrix * mv;',
    '  float size = pointSize * pixelsPerMetre / (orthographic > 0.5 ? 1.0 : max(-mv.z, 0.01));',
    '  gl_PointSize = entry.a > 0.5 ? max(size, 1.0) : 0.0;',
    '  if (entry.a < 0.5) gl_Position = vec4(2.0, 2.0, 2.0, 1.0);', // hidden classes: off screen
    '  vColour = colourByConfidence > 0.5 ? ramp(confidence / 255.0) : entry.rgb;',
    '}',
  ].join('\n');

  const fragmentShader = [
    'varying vec3 vColour;',
    'void main() { gl_FragColor = vec4(vColour, 1.0); }',
  ].join('\n');

  function makePalette() {
    const data = new Uint8Array(256 * 4);
    for (let i = 0; i < 256; i++) { data[4 * i] = 128; data[4 * i + 1] = 128; data[4 * i + 2] = 128; data[4 * i + 3] = 255; }
    state.scene.classes.forEach(function (c, i) {
      data[4 * i] = c.color[0]; data[4 * i + 1] = c.color[1]; data[4 * i + 2] = c.color[2];
    });
    const texture = new THREE.DataTexture(data, 256, 1, THREE.RGBAFormat);
    texture.needsUpdate = true;
    return texture;
  }

  function makeMaterial(layer) {
    const m = layer.meta;
    return new THREE.ShaderMaterial({
      vertexShader: vertexShader, fragmentShader: fragmentShader,
      uniforms: {
        origin: { value: new THREE.Vector3(m.origin[0], m.origin[1], m.origin[2]) },
        scale: { value: m.scale },
        pointSize: { value: m.point_size },
        pixelsPerMetre: { value: 1 },
        orthographic: { value: 0 },
        colourByConfidence: { value: state.colourBy === 'confidence' ? 1 : 0 },
        palette: { value: state.paletteTexture },
      },
    });
  }

  function makePoints(layer) {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(layer.positions, 3));
    g.setAttribute('label', new THREE.BufferAttribute(layer.labels, 1));
    g.setAttribute('confidence', new THREE.BufferAttribute(layer.confidence, 1));
    const m = layer.meta;
    const lo = new THREE.Vector3().fromArray(m.bounds_min), hi = new THREE.Vector3().fromArray(m.bounds_max);
    g.boundingBox = new THREE.Box3(lo, hi);
    g.boundingSphere = g.boundingBox.getBoundingSphere(new THREE.Sphere());
    const points = new THREE.Points(g, makeMaterial(layer));
    points.frustumCulled = false;
    return points;
  }

  function poseMatrix(m16) { return new THREE.Matrix4().fromArray(m16).transpose(); } // row-major in the file

  function makeFrusta(T_W_B) {
    const group = new THREE.Group();
    (state.scene.cameras || []).forEach(function (cam) {
      const depth = 3.0, corners = [[0, 0], [cam.width, 0], [cam.width, cam.height], [0, cam.height]];
      const far = corners.map(function (uv) {
        return new THREE.Vector3((uv[0] - cam.cx) / cam.fx * depth, (uv[1] - cam.cy) / cam.fy * depth, depth);
      });
      const o = new THREE.Vector3(0, 0, 0), pts = [];
      for (let i = 0; i < 4; i++) pts.push(o, far[i], far[i], far[(i + 1) % 4]);
      const g = new THREE.BufferGeometry().setFromPoints(pts);
      const line = new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: 0xff00ff }));
      line.matrixAutoUpdate = false;
      line.matrix.copy(poseMatrix(T_W_B)).multiply(poseMatrix(cam.T_B_C));
      group.add(line);
    });
    return group;
  }

  function makeTrajectory(upTo) {
    const t = state.scene.trajectory || [];
    const pts = [];
    for (let i = 0; i < t.length && t[i][0] <= upTo; i++) pts.push(new THREE.Vector3(t[i][1], t[i][2], t[i][3]));
    if (pts.length < 2) return null;
    return new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts), new THREE.LineBasicMaterial({ color: 0xffffff }));
  }

  // ---- camera and controls -------------------------------------------------------------------

  const view = { target: new THREE.Vector3(), distance: 50, azimuth: -Math.PI / 2, elevation: 0.9, top: false, radius: 50 };

  function placeCamera() {
    const w = state.renderer.domElement.clientWidth || 1, h = state.renderer.domElement.clientHeight || 1;
    let camera;
    if (view.top) {
      const half = view.radius, aspect = w / h;
      const hw = aspect >= 1 ? half * aspect : half, hh = aspect >= 1 ? half : half / aspect;
      camera = new THREE.OrthographicCamera(-hw, hw, hh, -hh, 0.1, 10000);
      camera.position.set(view.target.x, view.target.y, view.target.z + 1000);
      camera.up.set(0, 1, 0);
      camera.lookAt(view.target);
      setPixelsPerMetre(h / (2 * hh), 1);
    } else {
      camera = new THREE.PerspectiveCamera(55, w / h, 0.1, 20000);
      const e = view.elevation, a = view.azimuth;
      camera.position.set(view.target.x + view.distance * Math.cos(e) * Math.cos(a),
                          view.target.y + view.distance * Math.cos(e) * Math.sin(a),
                          view.target.z + view.distance * Math.sin(e));
      camera.up.set(0, 0, 1);
      camera.lookAt(view.target);
      setPixelsPerMetre(h / (2 * Math.tan(55 * Math.PI / 360)), 0);
    }
    state.camera = camera;
  }

  function setPixelsPerMetre(ppm, ortho) {
    [state.mapPoints, state.scanPoints].forEach(function (p) {
      if (!p) return;
      p.material.uniforms.pixelsPerMetre.value = ppm * window.devicePixelRatio;
      p.material.uniforms.orthographic.value = ortho;
    });
  }

  function draw() {
    placeCamera();
    state.renderer.render(state.world, state.camera);
  }

  function attachControls(canvas) {
    let drag = null;
    canvas.addEventListener('contextmenu', function (e) { e.preventDefault(); });
    canvas.addEventListener('pointerdown', function (e) {
      drag = { x: e.clientX, y: e.clientY, pan: e.button !== 0 || e.shiftKey };
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener('pointerup', function () { drag = null; });
    canvas.addEventListener('pointermove', function (e) {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX; drag.y = e.clientY;
      if (drag.pan || view.top) {
        const k = (view.top ? view.radius : view.distance) * 2 / canvas.clientHeight;
        const right = new THREE.Vector3(), up = new THREE.Vector3();
        state.camera.matrixWorld.extractBasis(right, up, new THREE.Vector3());
        if (!view.top) { up.set(-Math.cos(view.azimuth), -Math.sin(view.azimuth), 0); }
        view.target.addScaledVector(right, -dx * k).addScaledVector(up, view.top ? dy * k : -dy * k);
      } else {
        view.azimuth -= dx * 0.005;
        view.elevation = Math.min(1.55, Math.max(-0.2, view.elevation + dy * 0.005));
      }
      draw();
    });
    canvas.addEventListener('wheel', function (e) {
      e.preventDefault();
      const f = Math.exp(e.deltaY * 0.001);
      if (view.top) view.radius *= f; else view.distance *= f;
      draw();
    }, { passive: false });
  }

  // ---- the page ------------------------------------------------------------------------------

  function classCounts(layer) {
    const counts = new Array(256).fill(0);
    for (let i = 0; i < layer.count; i++) counts[layer.labels[i]]++;
    return counts;
  }

  function buildLegend(layer) {
    const counts = layer ? classCounts(layer) : null;
    const legend = $('sf-legend');
    legend.textContent = '';
    const entries = state.scene.classes.map(function (c, i) { return { id: i, name: c.name, color: c.color }; });
    entries.push({ id: 255, name: 'unknown', color: [128, 128, 128] });
    entries.forEach(function (c) {
      if (counts && c.id === 255 && counts[255] === 0) return;
      const row = document.createElement('label');
      row.className = 'sf-class';
      const box = document.createElement('input');
      box.type = 'checkbox';
      box.checked = true;
      box.dataset.classId = c.id;
      box.addEventListener('change', function () {
        state.paletteTexture.image.data[4 * c.id + 3] = box.checked ? 255 : 0;
        state.paletteTexture.needsUpdate = true;
        draw();
      });
      const swatch = document.createElement('span');
      swatch.className = 'sf-swatch';
      swatch.style.background = 'rgb(' + c.color.join(',') + ')';
      const share = counts && layer.count ? ' ' + (100 * counts[c.id] / layer.count).toFixed(1) + ' %' : '';
      row.append(box, swatch, document.createTextNode(c.name + share));
      legend.appendChild(row);
    });
  }

  function frame(layer) {
    const m = layer.meta;
    const lo = new THREE.Vector3().fromArray(m.bounds_min), hi = new THREE.Vector3().fromArray(m.bounds_max);
    view.target.copy(lo).add(hi).multiplyScalar(0.5);
    const size = new THREE.Vector3().subVectors(hi, lo);
    view.radius = 0.5 * Math.max(size.x, size.y, 1) * 1.02;
    view.distance = 0.75 * Math.max(size.length(), 1);
  }

  function poseAt(stamp) {
    const t = state.scene.trajectory || [];
    if (!t.length) return null;
    let best = t[0];
    for (let i = 0; i < t.length; i++) if (Math.abs(t[i][0] - stamp) < Math.abs(best[0] - stamp)) best = t[i];
    return best[4];
  }

  function showScan(index) {
    const scans = state.scene.scans || [];
    state.scan = index;
    if (state.scanPoints) { state.world.remove(state.scanPoints); state.scanPoints = null; }
    if (state.frusta) { state.world.remove(state.frusta); state.frusta = null; }
    if (state.trajectoryDone) { state.world.remove(state.trajectoryDone); state.trajectoryDone = null; }
    const entry = scans[index];
    const stamp = entry ? entry.stamp : Infinity;
    state.trajectoryDone = makeTrajectory(stamp);
    if (state.trajectoryDone) state.world.add(state.trajectoryDone);
    const pose = entry && entry.T_W_B ? entry.T_W_B : poseAt(stamp);
    if (pose) { state.frusta = makeFrusta(pose); state.world.add(state.frusta); }
    if (!entry) { $('sf-scan-label').textContent = 'map only'; updateStatus(); draw(); return; }
    $('sf-scan-label').textContent = 'scan ' + (index + 1) + ' of ' + scans.length + ', t = ' + entry.stamp.toFixed(2) + ' s';
    withLayer(entry, function (layer) {
      if (state.scan !== index) return;
      state.scanPoints = makePoints(layer);
      state.world.add(state.scanPoints);
      if (!state.mapPoints) { frame(layer); buildLegend(layer); }
      updateStatus();
      draw();
    });
  }

  function updateStatus() {
    let n = 0;
    const parts = [];
    if (state.mapPoints) { n += state.mapLayer.count; parts.push(state.mapLayer.count.toLocaleString('en') + ' map voxels'); }
    if (state.scanPoints) {
      const l = state.layers[state.scene.scans[state.scan].name];
      n += l.count;
      parts.push(l.count.toLocaleString('en') + ' scan points' +
                 (l.meta.stride > 1 ? ' (one in ' + l.meta.stride + ' of ' + l.meta.source_count.toLocaleString('en') + ')' : ''));
    }
    document.body.dataset.pointsDrawn = n;
    $('sf-status').textContent = n.toLocaleString('en') + ' points drawn: ' + parts.join(', ');
  }

  function setColourBy(mode) {
    state.colourBy = mode;
    [state.mapPoints, state.scanPoints].forEach(function (p) {
      if (p) p.material.uniforms.colourByConfidence.value = mode === 'confidence' ? 1 : 0;
    });
    draw();
  }

  function resize() {
    const box = $('sf-canvas-box');
    state.renderer.setSize(box.clientWidth, box.clientHeight);
    draw();
  }

  function start() {
    if (!state.scene) { fail('data file data/scene.js is missing or empty: the viewer has nothing to draw'); return; }
    if (typeof THREE === 'undefined') { fail('three.min.js is missing: the viewer cannot draw'); return; }
    document.title = state.scene.title + ' - semfuse viewer';
    $('sf-title').textContent = state.scene.title;
    const params = new URLSearchParams(window.location.search);
    view.top = params.get('view') === 'top';
    if (params.get('colour') === 'confidence') state.colourBy = 'confidence';
    $('sf-colour').value = state.colourBy;
    $('sf-view').value = view.top ? 'top' : 'orbit';

    try {
      state.renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
    } catch (err) {
      fail('this browser cannot draw WebGL (' + err.message + ')');
      return;
    }
    state.renderer.setPixelRatio(window.devicePixelRatio);
    state.renderer.setClearColor(0x000000);
    $('sf-canvas-box').appendChild(state.renderer.domElement);
    state.renderer.setSize($('sf-canvas-box').clientWidth, $('sf-canvas-box').clientHeight);  // before the first frame
    state.world = new THREE.Scene();
    state.paletteTexture = makePalette();
    attachControls(state.renderer.domElement);
    window.addEventListener('resize', resize);
    $('sf-colour').addEventListener('change', function (e) { setColourBy(e.target.value); });
    $('sf-view').addEventListener('change', function (e) { view.top = e.target.value === 'top'; draw(); });

    const scans = state.scene.scans || [];
    const slider = $('sf-scan');
    slider.max = Math.max(scans.length - 1, 0);
    slider.disabled = scans.length < 2;
    slider.addEventListener('input', function () { showScan(+slider.value); });

    // Ready once the first frame holds every layer the page opens with: the map and the
    // selected scan (?scan=none: the map alone; ?scan=K: scan K; default: the last one).
    const wanted = params.get('scan');
    let initialScan = scans.length ? scans.length - 1 : -1;
    if (wanted === 'none') initialScan = -1;
    else if (wanted !== null && +wanted >= 0 && +wanted < scans.length) initialScan = +wanted;
    slider.value = Math.max(initialScan, 0);
    const finish = function () {
      // The frame is drawn (showScan drew it at the canvas's size); wait for the GPU to
      // finish it, so that the time below is the time the user waits.
      state.renderer.getContext().finish();
      document.body.dataset.drawMs = performance.now().toFixed(0);
      document.body.dataset.ready = '1';
    };
    const openScan = function () {
      if (initialScan < 0) { showScan(-1); finish(); return; }
      withLayer(scans[initialScan], function () { showScan(initialScan); finish(); });
    };
    if (state.scene.map) {
      withLayer(state.scene.map, function (layer) {
        state.mapLayer = layer;
        state.mapPoints = makePoints(layer);
        state.world.add(state.mapPoints);
        frame(layer);
        buildLegend(layer);
        openScan();
      });
    } else if (scans.length) {
      if (initialScan < 0) initialScan = scans.length - 1;
      openScan();
    } else {
      fail('the scene holds neither a map nor a scan');
    }
  }

  window.semfuseViewer = { start: start, state: state };
})();
