// fringe report: interactive point-cloud viewer (plain WebGL 1, no library).
// Data: #cloud-meta (JSON: n, extent, ...) and #cloud-data (base64 of n*3 f32 positions in the
// viewer frame, then n*3 u8 height colours, then n*3 u8 quality colours).
// Drag = rotate, Shift+drag or right-drag = pan, wheel = zoom, double-click = reset.
// Without WebGL the canvas is replaced by a message and a static rendering; nothing is logged.
(function () {
  'use strict';
  function setStatus(key, value) {
    document.body.setAttribute('data-' + key, String(value));
  }
  var canvas = document.getElementById('cloud-canvas');
  if (!canvas) {
    setStatus('viewer', 'none');
    return;
  }
  var msg = document.getElementById('cloud-msg');
  var fallback = document.getElementById('cloud-fallback');
  var controls = document.getElementById('cloud-controls');

  function degrade(text, status) {
    canvas.hidden = true;
    if (controls) controls.hidden = true;
    msg.textContent = text;
    msg.hidden = false;
    if (fallback) fallback.hidden = false;
    setStatus('viewer', status);
  }

  var meta = JSON.parse(document.getElementById('cloud-meta').textContent);
  var gl = null;
  try {
    var opts = { antialias: true, failIfMajorPerformanceCaveat: false };
    gl = canvas.getContext('webgl', opts) || canvas.getContext('experimental-webgl', opts);
  } catch (e) {
    gl = null;
  }
  if (!gl) {
    degrade('WebGL is not available in this browser, so the interactive 3-D view is switched off. ' +
      'Below is a fixed view of the same point cloud.', 'no-webgl');
    return;
  }

  // ---- data
  var text = document.getElementById('cloud-data').textContent.replace(/\s+/g, '');
  var bin = window.atob(text);
  var bytes = new Uint8Array(bin.length);
  for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  var n = meta.n | 0;
  if (bytes.length < n * 18) {
    degrade('The embedded point cloud is truncated (' + bytes.length + ' bytes for ' + n + ' points).', 'error');
    return;
  }
  // Positions are little-endian float32: read through a DataView so any host byte order works.
  var pos = new Float32Array(n * 3);
  var dv = new DataView(bytes.buffer);
  for (i = 0; i < n * 3; i++) pos[i] = dv.getFloat32(i * 4, true);
  var colHeight = bytes.subarray(n * 12, n * 15);
  var colQuality = bytes.subarray(n * 15, n * 18);

  // ---- shaders
  var VS = [
    'attribute vec3 aPos;',
    'attribute vec3 aCol;',
    'uniform mat4 uMvp;',
    'uniform float uSize;',
    'varying vec3 vCol;',
    'void main() {',
    '  gl_Position = uMvp * vec4(aPos, 1.0);',
    '  gl_PointSize = uSize;',
    '  vCol = aCol;',
    '}'
  ].join('\n');
  var FS = [
    'precision mediump float;',
    'varying vec3 vCol;',
    'void main() {',
    '  gl_FragColor = vec4(vCol, 1.0);',
    '}'
  ].join('\n');
  function shader(type, src) {
    var s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) {
      throw new Error('shader: ' + gl.getShaderInfoLog(s));
    }
    return s;
  }
  var prog;
  try {
    prog = gl.createProgram();
    gl.attachShader(prog, shader(gl.VERTEX_SHADER, VS));
    gl.attachShader(prog, shader(gl.FRAGMENT_SHADER, FS));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error('link: ' + gl.getProgramInfoLog(prog));
  } catch (e) {
    degrade('The 3-D view could not start (' + e.message + '). Below is a fixed view of the point cloud.', 'error');
    return;
  }
  var aPos = gl.getAttribLocation(prog, 'aPos');
  var aCol = gl.getAttribLocation(prog, 'aCol');
  var uMvp = gl.getUniformLocation(prog, 'uMvp');
  var uSize = gl.getUniformLocation(prog, 'uSize');

  var posBuf = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, posBuf);
  gl.bufferData(gl.ARRAY_BUFFER, pos, gl.STATIC_DRAW);
  var colBufs = {};
  [['height', colHeight], ['quality', colQuality]].forEach(function (p) {
    var b = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, b);
    gl.bufferData(gl.ARRAY_BUFFER, p[1], gl.STATIC_DRAW);
    colBufs[p[0]] = b;
  });

  // ---- column-major 4x4 matrices
  function mul(a, b) {
    var o = new Float32Array(16);
    for (var c = 0; c < 4; c++) {
      for (var r = 0; r < 4; r++) {
        var s = 0;
        for (var k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
        o[c * 4 + r] = s;
      }
    }
    return o;
  }
  function perspective(fovy, aspect, near, far) {
    var f = 1 / Math.tan(fovy / 2);
    var nf = 1 / (near - far);
    return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0]);
  }
  function translate(x, y, z) {
    return new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, x, y, z, 1]);
  }
  function scale(s) {
    return new Float32Array([s, 0, 0, 0, 0, s, 0, 0, 0, 0, s, 0, 0, 0, 0, 1]);
  }
  function rotX(t) {
    var c = Math.cos(t), s = Math.sin(t);
    return new Float32Array([1, 0, 0, 0, 0, c, s, 0, 0, -s, c, 0, 0, 0, 0, 1]);
  }
  function rotY(t) {
    var c = Math.cos(t), s = Math.sin(t);
    return new Float32Array([c, 0, -s, 0, 0, 1, 0, 0, s, 0, c, 0, 0, 0, 0, 1]);
  }

  // ---- view state
  var INITIAL = { yaw: 0.5, pitch: 0.35, dist: 1.8, panX: 0, panY: 0 };
  var view = {};
  function reset() {
    for (var k in INITIAL) view[k] = INITIAL[k];
    request();
  }
  var mode = 'height';
  var sizeInput = document.getElementById('cloud-size');
  var pending = false;
  function request() {
    if (!pending) {
      pending = true;
      window.requestAnimationFrame(draw);
    }
  }
  function draw() {
    pending = false;
    var dpr = window.devicePixelRatio || 1;
    var w = Math.max(1, Math.round(canvas.clientWidth * dpr));
    var h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
    }
    gl.viewport(0, 0, w, h);
    gl.clearColor(0.11, 0.118, 0.141, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.useProgram(prog);
    var model = mul(rotX(view.pitch), mul(rotY(view.yaw), scale(1 / meta.extent)));
    var mv = mul(translate(view.panX, view.panY, -view.dist), model);
    gl.uniformMatrix4fv(uMvp, false, mul(perspective(40 * Math.PI / 180, w / h, 0.01, 100), mv));
    gl.uniform1f(uSize, (sizeInput ? Number(sizeInput.value) : 2) * dpr);
    gl.bindBuffer(gl.ARRAY_BUFFER, posBuf);
    gl.enableVertexAttribArray(aPos);
    gl.vertexAttribPointer(aPos, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, colBufs[mode]);
    gl.enableVertexAttribArray(aCol);
    gl.vertexAttribPointer(aCol, 3, gl.UNSIGNED_BYTE, true, 0, 0);
    gl.drawArrays(gl.POINTS, 0, n);
  }

  // ---- interaction (pointer events: mouse, pen and touch)
  var drag = null;
  canvas.addEventListener('pointerdown', function (e) {
    drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
    if (canvas.setPointerCapture) canvas.setPointerCapture(e.pointerId);
    e.preventDefault();
  });
  canvas.addEventListener('pointermove', function (e) {
    if (!drag) return;
    var dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX;
    drag.y = e.clientY;
    if (drag.pan) {
      var k = view.dist * 0.0015;
      view.panX += dx * k;
      view.panY -= dy * k;
    } else {
      view.yaw += dx * 0.01;
      view.pitch = Math.max(-1.55, Math.min(1.55, view.pitch + dy * 0.01));
    }
    request();
  });
  function endDrag() {
    drag = null;
  }
  canvas.addEventListener('pointerup', endDrag);
  canvas.addEventListener('pointercancel', endDrag);
  canvas.addEventListener('wheel', function (e) {
    e.preventDefault();
    view.dist = Math.max(0.2, Math.min(20, view.dist * Math.exp(e.deltaY * 0.001)));
    request();
  }, { passive: false });
  canvas.addEventListener('dblclick', reset);
  canvas.addEventListener('contextmenu', function (e) {
    e.preventDefault();
  });
  canvas.addEventListener('webglcontextlost', function (e) {
    e.preventDefault();
    degrade('The WebGL context was lost (the graphics driver reset). Reload the page to get the 3-D view back.', 'lost');
  });
  window.addEventListener('resize', request);
  if (sizeInput) sizeInput.addEventListener('input', request);
  var buttons = document.querySelectorAll('[data-colour]');
  function pick(m) {
    mode = m;
    for (var j = 0; j < buttons.length; j++) {
      buttons[j].setAttribute('aria-pressed', buttons[j].getAttribute('data-colour') === m ? 'true' : 'false');
    }
    var legends = document.querySelectorAll('[data-legend]');
    for (j = 0; j < legends.length; j++) legends[j].hidden = legends[j].getAttribute('data-legend') !== m;
    request();
  }
  for (var b = 0; b < buttons.length; b++) {
    buttons[b].addEventListener('click', function (e) {
      pick(e.currentTarget.getAttribute('data-colour'));
    });
  }
  var resetButton = document.getElementById('cloud-reset');
  if (resetButton) resetButton.addEventListener('click', reset);

  for (var key in INITIAL) view[key] = INITIAL[key];
  pick('height');
  draw(); // first frame synchronously, so a screenshot taken at load shows it
  var err = gl.getError();
  setStatus('viewer', err === gl.NO_ERROR ? 'webgl' : 'gl-error-' + err);
  setStatus('points', n);
})();
