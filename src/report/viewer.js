// scanplan report: the interactive 3D view. Our own small WebGL 1 code, no
// library and no network: it reads the JSON in #view3d-data (see
// src/report/view3d.rs) and draws into #view3d-canvas. State goes into the
// DOM: #view3d data-status = "drawn" (data-drawn, data-rect) or "error"
// (data-error, and the reason shown over the canvas).
(function () {
  "use strict";
  var root = document.getElementById("view3d");
  if (!root) return;
  var canvas = document.getElementById("view3d-canvas");
  var msg = document.getElementById("view3d-message");

  // The canvas's rectangle on the page, CSS px: "x,y,w,h".
  function markRect() {
    var r = canvas.getBoundingClientRect();
    root.setAttribute("data-rect", [r.left + window.scrollX, r.top + window.scrollY, r.width, r.height].map(Math.round).join(","));
  }

  function fail(text) {
    markRect();
    root.setAttribute("data-status", "error");
    root.setAttribute("data-error", text);
    msg.textContent = "3D view unavailable: " + text;
    msg.style.display = "block";
  }

  var data;
  try {
    data = JSON.parse(document.getElementById("view3d-data").textContent);
  } catch (e) {
    fail("its data does not parse (" + e.message + ")");
    return;
  }
  var gl = null;
  try {
    var opts = { alpha: false, antialias: true, preserveDrawingBuffer: true };
    gl = canvas.getContext("webgl", opts) || canvas.getContext("experimental-webgl", opts);
  } catch (e) {
    gl = null;
  }
  if (!gl) {
    fail("this browser gave no WebGL context (WebGL or hardware acceleration is off)");
    return;
  }

  // ---- 4x4 matrices, column-major ----
  function perspective(fovy, aspect, near, far) {
    var f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0];
  }
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function add(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
  function scale(a, s) { return [a[0] * s, a[1] * s, a[2] * s]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function cross(a, b) {
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  }
  function norm(a) {
    var l = Math.sqrt(dot(a, a));
    return l > 1e-12 ? scale(a, 1 / l) : [0, 0, 0];
  }
  function lookAt(eye, at, up) {
    var z = norm(sub(eye, at)), x = norm(cross(up, z)), y = cross(z, x);
    return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
      -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
  }
  function mul(a, b) {
    var o = new Array(16);
    for (var c = 0; c < 4; c++) {
      for (var r = 0; r < 4; r++) {
        var s = 0;
        for (var k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
        o[c * 4 + r] = s;
      }
    }
    return o;
  }

  // ---- colours ----
  var SPEED_STOPS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [220, 200, 30]];
  function speedColour(t) {
    t = Math.max(0, Math.min(1, t)) * (SPEED_STOPS.length - 1);
    var i = Math.min(Math.floor(t), SPEED_STOPS.length - 2), f = t - i;
    var a = SPEED_STOPS[i], b = SPEED_STOPS[i + 1];
    return [(a[0] + (b[0] - a[0]) * f) / 255, (a[1] + (b[1] - a[1]) * f) / 255, (a[2] + (b[2] - a[2]) * f) / 255];
  }
  // As report::count_colour: 0 red, 1 orange, 2 light green, >= 3 green.
  var COUNT_RGB = [[215, 48, 39], [253, 174, 97], [166, 217, 106], [26, 152, 80]];
  var CLASS_RGB = [[178, 178, 166], [70, 70, 78], [150, 110, 70], [200, 190, 210]];
  var CLASS_NAMES = ["ground", "target", "obstacles", "other"];
  var PASSING_RGB = [31, 119, 180];
  var KEEP_OUT_RGB = [148, 103, 189];
  var ELLIPSOID_RGB = [118, 73, 170];
  var BACKGROUND = [238 / 255, 241 / 255, 245 / 255];
  function unit(c) { return [c[0] / 255, c[1] / 255, c[2] / 255]; }
  function css(c) { return "rgb(" + c[0] + "," + c[1] + "," + c[2] + ")"; }

  // ---- GL programs ----
  var FRAG = "precision mediump float; varying vec3 v_col; uniform float u_alpha; uniform float u_round;" +
    "void main(){ if(u_round>0.5){ vec2 d=gl_PointCoord-vec2(0.5); if(dot(d,d)>0.25) discard; }" +
    " gl_FragColor=vec4(v_col,u_alpha); }";
  var VERT_BASIC = "attribute vec3 a_pos; attribute vec3 a_col; uniform mat4 u_mvp; uniform float u_size;" +
    " varying vec3 v_col; void main(){ gl_Position=u_mvp*vec4(a_pos,1.0); gl_PointSize=u_size; v_col=a_col; }";
  // Screen-space thick lines: each segment a quad of two triangles.
  var VERT_LINE = "attribute vec3 a_a; attribute vec3 a_b; attribute vec2 a_ts; attribute vec3 a_col;" +
    " uniform mat4 u_mvp; uniform vec2 u_half; uniform float u_size; varying vec3 v_col;" +
    " void main(){ vec4 ca=u_mvp*vec4(a_a,1.0); vec4 cb=u_mvp*vec4(a_b,1.0);" +
    " vec2 sa=ca.xy/max(ca.w,1e-4)*u_half; vec2 sb=cb.xy/max(cb.w,1e-4)*u_half;" +
    " vec2 d=sb-sa; float l=length(d); d= l>1e-6 ? d/l : vec2(1.0,0.0); vec2 n=vec2(-d.y,d.x);" +
    " vec4 p= a_ts.x<0.5 ? ca : cb; p.xy+=n*a_ts.y*0.5*u_size/u_half*p.w; gl_Position=p; v_col=a_col; }";

  function compile(gl, type, src) {
    var s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error("shader: " + gl.getShaderInfoLog(s));
    return s;
  }
  function program(gl, vs, attribs) {
    var p = gl.createProgram();
    gl.attachShader(p, compile(gl, gl.VERTEX_SHADER, vs));
    gl.attachShader(p, compile(gl, gl.FRAGMENT_SHADER, FRAG));
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error("program: " + gl.getProgramInfoLog(p));
    var a = {}, u = {};
    attribs.forEach(function (n) { a[n[0]] = { loc: gl.getAttribLocation(p, n[0]), size: n[1] }; });
    ["u_mvp", "u_size", "u_alpha", "u_round", "u_half"].forEach(function (n) { u[n] = gl.getUniformLocation(p, n); });
    var stride = attribs.reduce(function (s, n) { return s + n[1]; }, 0);
    return { p: p, a: a, u: u, attribs: attribs, stride: stride };
  }

  // A drawable: vertices (Float32Array, the program's layout), GL mode, size, alpha.
  function mesh(gl, prog, mode, verts, o) {
    var buf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(verts), gl.STATIC_DRAW);
    return {
      prog: prog, mode: mode, buf: buf, count: verts.length / prog.stride, size: o.size || 1,
      alpha: o.alpha === undefined ? 1 : o.alpha, round: !!o.round, group: o.group, transparent: !!o.transparent
    };
  }

  // Segment list [[p, q, colP, colQ], ...] -> thick-line vertices.
  function lineVerts(segs) {
    var v = [];
    segs.forEach(function (s) {
      var a = s[0], b = s[1], ca = s[2], cb = s[3];
      var corners = [[0, 1, ca], [0, -1, ca], [1, 1, cb], [1, 1, cb], [0, -1, ca], [1, -1, cb]];
      corners.forEach(function (k) {
        v.push(a[0], a[1], a[2], b[0], b[1], b[2], k[0], k[1], k[2][0], k[2][1], k[2][2]);
      });
    });
    return v;
  }
  function polyline(pts, cols) {
    var segs = [];
    for (var i = 0; i + 1 < pts.length; i++) segs.push([pts[i], pts[i + 1], cols[i], cols[i + 1]]);
    return segs;
  }
  function triples(a) {
    var o = [];
    for (var i = 0; i + 2 < a.length; i += 3) o.push([a[i], a[i + 1], a[i + 2]]);
    return o;
  }

  // ---- scene geometry ----
  function cloudVerts(c) {
    var v = [];
    for (var i = 0; i < c.class.length; i++) {
      var col = unit(CLASS_RGB[c["class"][i]] || CLASS_RGB[3]);
      v.push(c.xyz_enu_m[3 * i], c.xyz_enu_m[3 * i + 1], c.xyz_enu_m[3 * i + 2], col[0], col[1], col[2]);
    }
    return v;
  }

  // A square in each cell's tangent plane, lifted off the surface a little.
  function cellVerts(cells, counts) {
    var v = [];
    var n = cells.radius_m.length;
    for (var i = 0; i < n; i++) {
      var c = [cells.centre_enu_m[3 * i], cells.centre_enu_m[3 * i + 1], cells.centre_enu_m[3 * i + 2]];
      var nn = norm([cells.normal[3 * i], cells.normal[3 * i + 1], cells.normal[3 * i + 2]]);
      var r = Math.max(cells.radius_m[i], 0.05);
      var t = Math.abs(nn[2]) < 0.9 ? [0, 0, 1] : [1, 0, 0];
      var e1 = scale(norm(cross(nn, t)), r), e2 = scale(norm(cross(nn, e1)), r);
      c = add(c, scale(nn, 0.03));
      var k = counts && counts.length ? Math.min(counts[i], 3) : 0;
      var col = counts && counts.length ? unit(COUNT_RGB[k]) : [0.55, 0.55, 0.6];
      var p = [add(add(c, e1), e2), add(sub(c, e1), e2), sub(sub(c, e1), e2), sub(add(c, e1), e2)];
      [0, 1, 2, 0, 2, 3].forEach(function (j) { v.push(p[j][0], p[j][1], p[j][2], col[0], col[1], col[2]); });
    }
    return v;
  }

  function hullVerts(ks) {
    var v = [], light = norm([0.3, -0.5, 0.8]);
    ks.forEach(function (k) {
      var h = k.hull_enu_m, t = k.hull_triangles;
      for (var i = 0; i + 2 < t.length; i += 3) {
        var p = [t[i], t[i + 1], t[i + 2]].map(function (j) { return [h[3 * j], h[3 * j + 1], h[3 * j + 2]]; });
        var s = 0.55 + 0.45 * Math.abs(dot(norm(cross(sub(p[1], p[0]), sub(p[2], p[0]))), light));
        var col = unit(KEEP_OUT_RGB).map(function (x) { return x * s; });
        p.forEach(function (q) { v.push(q[0], q[1], q[2], col[0], col[1], col[2]); });
      }
    });
    return v;
  }

  // Three principal circles and two latitude rings per ellipsoid.
  function ellipsoidSegs(ks) {
    var segs = [], col = unit(ELLIPSOID_RGB), N = 48;
    ks.forEach(function (k) {
      var c = k.centre_enu_m, a = k.semi_axes_m, R = k.axes;
      function at(s) {
        var o = [c[0], c[1], c[2]];
        for (var i = 0; i < 3; i++) for (var j = 0; j < 3; j++) o[i] += R[3 * i + j] * a[j] * s[j];
        return o;
      }
      var rings = [function (t) { return [Math.cos(t), Math.sin(t), 0]; },
        function (t) { return [Math.cos(t), 0, Math.sin(t)]; },
        function (t) { return [0, Math.cos(t), Math.sin(t)]; },
        function (t) { return [0.707 * Math.cos(t), 0.707 * Math.sin(t), 0.707]; },
        function (t) { return [0.707 * Math.cos(t), 0.707 * Math.sin(t), -0.707]; }];
      rings.forEach(function (f) {
        for (var i = 0; i < N; i++) {
          segs.push([at(f(2 * Math.PI * i / N)), at(f(2 * Math.PI * (i + 1) / N)), col, col]);
        }
      });
    });
    return segs;
  }

  // Camera axes as views::camera::Pose::axes: forward, right, up (ENU).
  function poseAxes(yaw, pitch) {
    var cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    var f = [cp * cy, cp * sy, sp], r = [sy, -cy, 0];
    return [f, r, cross(r, f)];
  }

  function frustumSegs(layer, depth, fov) {
    var segs = [], th = Math.tan(fov[0] / 2), tv = Math.tan(fov[1] / 2);
    var own = unit(layer.colour);
    for (var i = 0; i < layer.image_kind.length; i++) {
      var kind = layer.image_kind[i];
      if (kind === 3) continue;
      var im = layer.images.slice(5 * i, 5 * i + 5), c = [im[0], im[1], im[2]];
      var ax = poseAxes(im[3], im[4]);
      var col = kind === 1 ? unit(PASSING_RGB) : own;
      var q = [[1, 1], [-1, 1], [-1, -1], [1, -1]].map(function (s) {
        return add(c, scale(add(ax[0], add(scale(ax[1], s[0] * th), scale(ax[2], s[1] * tv))), depth));
      });
      for (var j = 0; j < 4; j++) {
        segs.push([c, q[j], col, col]);
        segs.push([q[j], q[(j + 1) % 4], col, col]);
      }
      // A tick on the image's top edge: which way is up.
      var top = add(c, scale(add(ax[0], scale(ax[2], tv * 1.35)), depth));
      segs.push([q[0], top, col, col], [top, q[1], col, col]);
    }
    return segs;
  }

  function dotVerts(layer) {
    var v = [], col = unit(layer.colour);
    for (var i = 0; i < layer.image_kind.length; i++) {
      if (layer.image_kind[i] !== 3) continue;
      v.push(layer.images[5 * i], layer.images[5 * i + 1], layer.images[5 * i + 2], col[0], col[1], col[2]);
    }
    return v;
  }

  function pathSegs(layer, vmax) {
    var pts = triples(layer.path_enu_m), cols = [];
    var flown = layer.style === "flown";
    for (var i = 0; i < pts.length; i++) {
      cols.push(!flown && layer.speed_m_s.length ? speedColour(layer.speed_m_s[i] / vmax) : unit(layer.colour));
    }
    return polyline(pts, cols);
  }

  // ---- the view ----
  function start(gl, d) {
    var basic = program(gl, VERT_BASIC, [["a_pos", 3], ["a_col", 3]]);
    var line = program(gl, VERT_LINE, [["a_a", 3], ["a_b", 3], ["a_ts", 2], ["a_col", 3]]);
    var lo = d.fit_enu_m[0], hi = d.fit_enu_m[1];
    var centre = scale(add(lo, hi), 0.5);
    var radius = Math.max(0.5 * Math.sqrt(dot(sub(hi, lo), sub(hi, lo))), 1);
    var dpr = window.devicePixelRatio || 1;
    var vmax = 0;
    d.layers.forEach(function (l) {
      if (l.style === "plan") l.speed_m_s.forEach(function (s) { vmax = Math.max(vmax, s); });
    });
    vmax = Math.max(vmax, 0.1);
    var depth = 0.035 * radius;
    var meshes = [];
    var shown = { cloud: true, keepouts: true, cells: true };
    meshes.push(mesh(gl, basic, gl.POINTS, cloudVerts(d.cloud), { size: 2 * dpr, group: "cloud" }));
    var cellMesh = null;
    var coverage = d.layers.findIndex(function (l) { return l.cell_counts.length > 0; });
    function setCoverage(i) {
      coverage = i;
      if (cellMesh) gl.deleteBuffer(cellMesh.buf);
      var counts = i >= 0 ? d.layers[i].cell_counts : null;
      cellMesh = mesh(gl, basic, gl.TRIANGLES, cellVerts(d.cells, counts), { group: "cells" });
    }
    setCoverage(coverage);
    d.layers.forEach(function (l, i) {
      var g = "layer" + i, flown = l.style === "flown";
      shown[g] = !!l.visible;
      meshes.push(mesh(gl, line, gl.TRIANGLES, lineVerts(pathSegs(l, vmax)), { size: (flown ? 1.6 : 3.2) * dpr, group: g }));
      meshes.push(mesh(gl, line, gl.TRIANGLES, lineVerts(frustumSegs(l, depth, d.fov_rad)), { size: 1.3 * dpr, group: g }));
      meshes.push(mesh(gl, basic, gl.POINTS, dotVerts(l), { size: 6 * dpr, round: true, group: g }));
    });
    meshes.push(mesh(gl, basic, gl.POINTS, d.home_enu_m.concat([0, 0, 0]), { size: 9 * dpr, round: true, group: "always" }));
    meshes.push(mesh(gl, line, gl.TRIANGLES, lineVerts(ellipsoidSegs(d.keep_outs)), { size: 1 * dpr, alpha: 0.55, group: "keepouts", transparent: true }));
    meshes.push(mesh(gl, basic, gl.TRIANGLES, hullVerts(d.keep_outs), { alpha: 0.22, group: "keepouts", transparent: true }));

    var cam = {};
    function reset() {
      cam.at = centre.slice();
      cam.az = -Math.PI / 3;
      cam.el = 0.5;
      cam.dist = 0.9 * radius / Math.tan(Math.PI / 8);
    }
    reset();

    function draw() {
      var w = Math.max(1, Math.round(canvas.clientWidth * dpr)), h = Math.max(1, Math.round(canvas.clientHeight * dpr));
      if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
      gl.viewport(0, 0, w, h);
      gl.clearColor(BACKGROUND[0], BACKGROUND[1], BACKGROUND[2], 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.enable(gl.DEPTH_TEST);
      var eye = add(cam.at, scale([Math.cos(cam.el) * Math.cos(cam.az), Math.cos(cam.el) * Math.sin(cam.az), Math.sin(cam.el)], cam.dist));
      var up = Math.abs(Math.cos(cam.el)) < 1e-3 ? [Math.cos(cam.az), Math.sin(cam.az), 0] : [0, 0, 1];
      var mvp = mul(perspective(Math.PI / 4, w / h, cam.dist / 200, cam.dist * 20), lookAt(eye, cam.at, up));
      var all = meshes.concat([cellMesh]);
      var opaque = all.filter(function (m) { return !m.transparent; });
      var clear = all.filter(function (m) { return m.transparent; });
      gl.disable(gl.BLEND);
      gl.depthMask(true);
      opaque.forEach(function (m) { drawMesh(gl, m, mvp, w, h, shown); });
      gl.enable(gl.BLEND);
      gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
      gl.depthMask(false);
      clear.forEach(function (m) { drawMesh(gl, m, mvp, w, h, shown); });
      gl.depthMask(true);
    }

    var pending = false;
    function redraw() {
      if (pending) return;
      pending = true;
      window.requestAnimationFrame(function () { pending = false; draw(); });
    }
    controls(d, shown, vmax, redraw, setCoverage, function () { return coverage; });
    mouse(cam, radius, redraw, reset);
    window.addEventListener("resize", redraw);

    draw();
    var err = gl.getError();
    if (err !== gl.NO_ERROR) throw new Error("WebGL error " + err + " while drawing");
    drawn(d);
  }

  // Says on the section what was drawn; hides the message.
  function drawn(d) {
    var n = d.layers.reduce(function (s, l) { return s + l.image_kind.length; }, 0);
    var nPath = d.layers.reduce(function (s, l) { return s + l.path_enu_m.length / 3; }, 0);
    root.setAttribute("data-drawn", d.cloud["class"].length + " points, " + d.cells.radius_m.length +
      " cells, " + n + " images, " + nPath + " path vertices");
    markRect();
    root.setAttribute("data-status", "drawn");
    msg.style.display = "none";
  }


  function drawMesh(gl, m, mvp, w, h, shown) {
    if (m.count === 0 || !(m.group === "always" || shown[m.group])) return;
    var p = m.prog;
    gl.useProgram(p.p);
    gl.bindBuffer(gl.ARRAY_BUFFER, m.buf);
    var off = 0;
    p.attribs.forEach(function (a) {
      var loc = p.a[a[0]].loc;
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, a[1], gl.FLOAT, false, p.stride * 4, off * 4);
      off += a[1];
    });
    gl.uniformMatrix4fv(p.u.u_mvp, false, new Float32Array(mvp));
    gl.uniform1f(p.u.u_size, m.size);
    gl.uniform1f(p.u.u_alpha, m.alpha);
    gl.uniform1f(p.u.u_round, m.round ? 1 : 0);
    if (p.u.u_half) gl.uniform2f(p.u.u_half, w / 2, h / 2);
    gl.drawArrays(m.mode, 0, m.count);
    p.attribs.forEach(function (a) { gl.disableVertexAttribArray(p.a[a[0]].loc); });
  }

  function mouse(cam, radius, redraw, reset) {
    var drag = null;
    canvas.addEventListener("contextmenu", function (e) { e.preventDefault(); });
    canvas.addEventListener("mousedown", function (e) {
      drag = { x: e.clientX, y: e.clientY, pan: e.button !== 0 || e.shiftKey };
      canvas.style.cursor = "grabbing";
      e.preventDefault();
    });
    window.addEventListener("mouseup", function () { drag = null; canvas.style.cursor = "grab"; });
    window.addEventListener("mousemove", function (e) {
      if (!drag) return;
      var dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX;
      drag.y = e.clientY;
      if (drag.pan) {
        var k = cam.dist * 0.0015;
        var right = [-Math.sin(cam.az), Math.cos(cam.az), 0];
        var upv = [-Math.sin(cam.el) * Math.cos(cam.az), -Math.sin(cam.el) * Math.sin(cam.az), Math.cos(cam.el)];
        cam.at = add(cam.at, add(scale(right, -dx * k), scale(upv, dy * k)));
      } else {
        cam.az -= dx * 0.008;
        cam.el = Math.max(-1.55, Math.min(1.55, cam.el + dy * 0.008));
      }
      redraw();
    });
    canvas.addEventListener("wheel", function (e) {
      e.preventDefault();
      cam.dist = Math.max(radius * 0.02, Math.min(radius * 50, cam.dist * Math.exp(e.deltaY * 0.001)));
      redraw();
    }, { passive: false });
    canvas.addEventListener("dblclick", function () { reset(); redraw(); });
  }

  function el(tag, attrs, text) {
    var e = document.createElement(tag);
    Object.keys(attrs || {}).forEach(function (k) { e.setAttribute(k, attrs[k]); });
    if (text !== undefined) e.textContent = text;
    return e;
  }

  function checkbox(box, label, key, shown, redraw, title) {
    var l = el("label", title ? { title: title } : {});
    var c = el("input", { type: "checkbox" });
    c.checked = !!shown[key];
    c.addEventListener("change", function () { shown[key] = c.checked; redraw(); });
    l.appendChild(c);
    l.appendChild(document.createTextNode(" " + label));
    box.appendChild(l);
  }

  function controls(d, shown, vmax, redraw, setCoverage, coverage) {
    var box = document.getElementById("view3d-controls");
    checkbox(box, "cloud", "cloud", shown, redraw);
    checkbox(box, "keep-outs (hull, ellipsoid)", "keepouts", shown, redraw);
    checkbox(box, "coverage cells", "cells", shown, redraw);
    d.layers.forEach(function (l, i) {
      checkbox(box, l.name, "layer" + i, shown, redraw, l.summary);
    });
    var withCells = d.layers.map(function (l, i) { return [l, i]; }).filter(function (x) { return x[0].cell_counts.length; });
    if (withCells.length > 0) {
      var lab = el("label", {}, "coverage of ");
      var sel = el("select", { id: "view3d-coverage" });
      withCells.forEach(function (x) {
        var o = el("option", { value: String(x[1]) }, x[0].name);
        if (x[1] === coverage()) o.selected = true;
        sel.appendChild(o);
      });
      sel.addEventListener("change", function () { setCoverage(Number(sel.value)); redraw(); });
      lab.appendChild(sel);
      box.appendChild(lab);
    }
    legend(d, vmax);
  }

  function legend(d, vmax) {
    var box = document.getElementById("view3d-legend");
    function row(parts) {
      var r = el("div");
      parts.forEach(function (p) { r.appendChild(p); });
      box.appendChild(r);
    }
    function sw(c) { return el("span", { "class": "sw", style: "background:" + css(c) }); }
    function txt(t) { return document.createTextNode(t); }
    var grad = SPEED_STOPS.map(css).join(",");
    row([txt("speed 0"), el("span", { "class": "bar", style: "background:linear-gradient(to right," + grad + ")" }), txt(vmax.toFixed(1) + " m/s")]);
    row([txt("cells seen by "), sw(COUNT_RGB[0]), txt("0 "), sw(COUNT_RGB[1]), txt("1 "), sw(COUNT_RGB[2]), txt("2 "), sw(COUNT_RGB[3]), txt("≥ 3 images")]);
    var kinds = [];
    d.layers.forEach(function (l) {
      var has = function (k) { return l.image_kind.indexOf(k) >= 0; };
      if (has(0)) kinds.push([l.colour, l.name + ": views"]);
      if (has(1)) kinds.push([PASSING_RGB, l.name + ": in passing"]);
      if (has(2) || has(3)) kinds.push([l.colour, l.name + ": captures"]);
    });
    kinds.slice(0, 8).forEach(function (k) { row([sw(k[0]), txt(k[1])]); });
    row([sw(CLASS_RGB[0]), txt(CLASS_NAMES[0] + " "), sw(CLASS_RGB[1]), txt(CLASS_NAMES[1] + " "), sw(CLASS_RGB[2]), txt(CLASS_NAMES[2])]);
    row([sw(KEEP_OUT_RGB), txt("keep-out hull and ellipsoid"), txt(" · "), sw([0, 0, 0]), txt("home")]);
  }

  // Last: the constants above are set by now.
  try {
    start(gl, data);
  } catch (e) {
    fail(e && e.message ? e.message : String(e));
  }
})();
