// The report's interactive 3-D view: a canvas-2D renderer (no WebGL, so it
// works in every browser, offline, and in print previews) for the layers
// the report embeds as JSON in <script id="scene3d">. Points are splatted
// as small squares and triangles filled with Lambert shading, all drawn
// back to front (painter's algorithm). Drag to turn, wheel to zoom,
// double-click to reset; the checkboxes show or hide each layer, and a
// points layer with several colourings (by distance, by view) offers them
// as radio buttons, with named swatches where the colours stand for names.
"use strict";

function decodeBase64(text) {
  const bin = atob(text);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

// Positions come as u16 triples over the scene's box.
function decodePositions(text, box) {
  const q = new Uint16Array(decodeBase64(text).buffer);
  const p = new Float32Array(q.length);
  for (let i = 0; i < q.length; i++) {
    const k = i % 3;
    p[i] = box.min[k] + (q[i] / 65535) * (box.max[k] - box.min[k]);
  }
  return p;
}

function decodeLayer(layer, box) {
  const out = { name: layer.name, kind: layer.kind, visible: layer.visible };
  out.pos = decodePositions(layer.positions, box);
  out.colorings = (layer.colorings || []).map(function (c) {
    return { name: c.name, colors: decodeBase64(c.colors), legend: c.legend || [] };
  });
  if (out.colorings.length) out.colors = out.colorings[0].colors;
  if (layer.indices) out.indices = new Uint32Array(decodeBase64(layer.indices).buffer);
  out.color = layer.color || [200, 200, 200];
  if (out.indices) out.normals = faceNormals(out.pos, out.indices);
  return out;
}

function faceNormals(pos, idx) {
  const n = new Float32Array(idx.length);
  for (let t = 0; t < idx.length; t += 3) {
    const a = idx[t] * 3, b = idx[t + 1] * 3, c = idx[t + 2] * 3;
    const ux = pos[b] - pos[a], uy = pos[b + 1] - pos[a + 1], uz = pos[b + 2] - pos[a + 2];
    const vx = pos[c] - pos[a], vy = pos[c + 1] - pos[a + 1], vz = pos[c + 2] - pos[a + 2];
    let nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const len = Math.hypot(nx, ny, nz) || 1;
    n[t] = nx / len; n[t + 1] = ny / len; n[t + 2] = nz / len;
  }
  return n;
}

// Camera: yaw about the picture's up, pitch toward it, distance in radii.
function initialCamera(scene) {
  return { yaw: scene.yaw || 0.6, pitch: scene.pitch || 0.45, zoom: 1 };
}

// Rotation of camera-frame data (x right, y down, z forward) into the
// view: turned by yaw and pitch about the scene's centre.
function viewMatrix(cam) {
  const cy = Math.cos(cam.yaw), sy = Math.sin(cam.yaw);
  const cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
  // Yaw about y (down), then pitch about x.
  return [
    cy, 0, -sy,
    sy * sp, cp, cy * sp,
    sy * cp, -sp, cy * cp,
  ];
}

function project(view, x, y, z) {
  const m = view.m, c = view.centre;
  const dx = x - c[0], dy = y - c[1], dz = z - c[2];
  const vx = m[0] * dx + m[1] * dy + m[2] * dz;
  const vy = m[3] * dx + m[4] * dy + m[5] * dz;
  const vz = m[6] * dx + m[7] * dy + m[8] * dz + view.dist;
  const s = view.focal / Math.max(vz, 1e-6 * view.dist);
  return [view.cx + vx * s, view.cy + vy * s, vz];
}

function makeView(scene, cam, canvas) {
  const focal = Math.min(canvas.width, canvas.height) * 1.6;
  const dist = (scene.radius * 2.7) / cam.zoom;
  return {
    m: viewMatrix(cam), centre: scene.centre, dist: dist,
    focal: focal, cx: canvas.width / 2, cy: canvas.height / 2,
    light: [-0.35, -0.55, -0.76],
  };
}

// Every visible point and triangle as a draw item: [depth, layer, index].
function collectItems(layers, view) {
  const items = [];
  layers.forEach(function (layer, li) {
    if (!layer.visible) return;
    const n = layer.indices ? layer.indices.length / 3 : layer.pos.length / 3;
    const scr = new Float32Array(layer.pos.length);
    for (let i = 0; i < layer.pos.length; i += 3) {
      const p = project(view, layer.pos[i], layer.pos[i + 1], layer.pos[i + 2]);
      scr[i] = p[0]; scr[i + 1] = p[1]; scr[i + 2] = p[2];
    }
    layer.screen = scr;
    for (let k = 0; k < n; k++) {
      let z;
      if (layer.indices) {
        const a = layer.indices[3 * k], b = layer.indices[3 * k + 1], c = layer.indices[3 * k + 2];
        z = (scr[3 * a + 2] + scr[3 * b + 2] + scr[3 * c + 2]) / 3;
      } else {
        z = scr[3 * k + 2];
      }
      items.push([z, li, k]);
    }
  });
  items.sort(function (a, b) { return b[0] - a[0]; });
  return items;
}

function shadeTriangle(layer, k, view) {
  const m = view.m, n = layer.normals;
  const nx = n[3 * k], ny = n[3 * k + 1], nz = n[3 * k + 2];
  const vx = m[0] * nx + m[1] * ny + m[2] * nz;
  const vy = m[3] * nx + m[4] * ny + m[5] * nz;
  const vz = m[6] * nx + m[7] * ny + m[8] * nz;
  const l = view.light;
  const lambert = Math.abs(vx * l[0] + vy * l[1] + vz * l[2]);
  const f = 0.3 + 0.7 * lambert;
  const c = layer.color;
  return "rgb(" + Math.round(c[0] * f) + "," + Math.round(c[1] * f) + "," + Math.round(c[2] * f) + ")";
}

function drawTriangle(ctx, layer, k, view) {
  const s = layer.screen, idx = layer.indices;
  const a = 3 * idx[3 * k], b = 3 * idx[3 * k + 1], c = 3 * idx[3 * k + 2];
  const fill = shadeTriangle(layer, k, view);
  ctx.fillStyle = fill;
  ctx.strokeStyle = fill;
  ctx.beginPath();
  ctx.moveTo(s[a], s[a + 1]);
  ctx.lineTo(s[b], s[b + 1]);
  ctx.lineTo(s[c], s[c + 1]);
  ctx.closePath();
  ctx.fill();
  ctx.stroke();
}

function drawPoint(ctx, layer, k, size) {
  const s = layer.screen, c = layer.colors;
  ctx.fillStyle = c
    ? "rgb(" + c[3 * k] + "," + c[3 * k + 1] + "," + c[3 * k + 2] + ")"
    : "rgb(" + layer.color.join(",") + ")";
  ctx.fillRect(s[3 * k] - size / 2, s[3 * k + 1] - size / 2, size, size);
}

function draw(state) {
  const ctx = state.canvas.getContext("2d");
  ctx.fillStyle = state.scene.background;
  ctx.fillRect(0, 0, state.canvas.width, state.canvas.height);
  const view = makeView(state.scene, state.cam, state.canvas);
  const size = Math.max(1.5, 2.2 * state.cam.zoom);
  ctx.lineWidth = 0.6;
  const items = collectItems(state.layers, view);
  for (const it of items) {
    const layer = state.layers[it[1]];
    if (layer.indices) drawTriangle(ctx, layer, it[2], view);
    else drawPoint(ctx, layer, it[2], size);
  }
  state.pending = false;
}

function redraw(state) {
  if (state.pending) return;
  state.pending = true;
  window.requestAnimationFrame(function () { draw(state); });
}

function attachControls(state) {
  const canvas = state.canvas;
  let last = null;
  canvas.addEventListener("pointerdown", function (e) {
    last = [e.clientX, e.clientY];
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointermove", function (e) {
    if (!last) return;
    state.cam.yaw += (e.clientX - last[0]) * 0.01;
    state.cam.pitch = Math.max(-1.55, Math.min(1.55, state.cam.pitch + (e.clientY - last[1]) * 0.01));
    last = [e.clientX, e.clientY];
    redraw(state);
  });
  canvas.addEventListener("pointerup", function () { last = null; });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    state.cam.zoom = Math.max(0.3, Math.min(8, state.cam.zoom * Math.exp(-e.deltaY * 0.001)));
    redraw(state);
  }, { passive: false });
  canvas.addEventListener("dblclick", function () {
    state.cam = initialCamera(state.scene);
    redraw(state);
  });
}

function layerToggles(state, box) {
  state.layers.forEach(function (layer) {
    const label = document.createElement("label");
    const input = document.createElement("input");
    input.type = "checkbox";
    input.checked = layer.visible;
    // A discrete choice draws at once; dragging and zooming coalesce
    // their redraws into animation frames.
    input.addEventListener("change", function () {
      layer.visible = input.checked;
      draw(state);
    });
    label.appendChild(input);
    label.appendChild(document.createTextNode(" " + layer.name));
    box.appendChild(label);
    if (layer.colorings.length > 1) colouringChoice(state, layer, box);
  });
}

function swatches(legend, div) {
  div.textContent = "";
  legend.forEach(function (entry) {
    const s = document.createElement("span");
    s.style.background = "rgb(" + entry[1].join(",") + ")";
    s.textContent = entry[0];
    div.appendChild(s);
  });
}

function colouringChoice(state, layer, box) {
  const group = document.createElement("div");
  group.className = "colourings";
  const legend = document.createElement("div");
  legend.className = "legend";
  layer.colorings.forEach(function (c, k) {
    const label = document.createElement("label");
    const input = document.createElement("input");
    input.type = "radio";
    input.name = "colouring-" + layer.name;
    input.checked = k === 0;
    input.addEventListener("change", function () {
      layer.colors = c.colors;
      swatches(c.legend, legend);
      draw(state);
    });
    label.appendChild(input);
    label.appendChild(document.createTextNode(" coloured by " + c.name));
    group.appendChild(label);
  });
  group.appendChild(legend);
  swatches(layer.colorings[0].legend, legend);
  box.appendChild(group);
}

// Figures whose pictures are shown small open full size on a click.
function attachZoom() {
  document.querySelectorAll("figure.zoom").forEach(function (f) {
    f.addEventListener("click", function () { f.classList.toggle("big"); });
  });
}

function startViewer() {
  attachZoom();
  const data = document.getElementById("scene3d");
  const canvas = document.getElementById("view3d");
  if (!data || !canvas) return;
  const scene = JSON.parse(data.textContent);
  const state = {
    scene: scene, canvas: canvas, cam: initialCamera(scene), pending: false,
    layers: scene.layers.map(function (l) { return decodeLayer(l, scene.box); }),
  };
  layerToggles(state, document.getElementById("layers3d"));
  attachControls(state);
  draw(state);
}

startViewer();
