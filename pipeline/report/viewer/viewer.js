// The report's 3D view: the registration heat map (the merged cloud coloured by each point's
// distance to the other scans) and the mesh, plain or coloured by its distance to the data.
// Reads the page's <script id="s2m-view-data"> (base64 typed arrays) and draws into #s2m-view.
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

function decode(base64, Type) {
  const bytes = Uint8Array.from(atob(base64), (c) => c.charCodeAt(0));
  return new Type(bytes.buffer);
}

// Signed distance in [-1, 1] of the scale: blue (behind) through near-white to red (in front).
function diverging(t, out, i) {
  const s = Math.max(-1, Math.min(1, t));
  const a = Math.abs(s);
  const far = s < 0 ? [0.13, 0.4, 0.85] : [0.85, 0.15, 0.1];
  const near = [0.92, 0.92, 0.88];
  for (let k = 0; k < 3; k++) out[3 * i + k] = near[k] + (far[k] - near[k]) * a;
}

// A share in [0, 1]: dark blue through green to yellow (a viridis-like ramp).
const RAMP = [
  [0.27, 0.0, 0.33],
  [0.23, 0.32, 0.55],
  [0.13, 0.57, 0.55],
  [0.37, 0.79, 0.38],
  [0.99, 0.91, 0.15],
];
function sequential(t, out, i) {
  const x = Math.max(0, Math.min(1, t)) * (RAMP.length - 1);
  const j = Math.min(RAMP.length - 2, Math.floor(x));
  const f = x - j;
  for (let k = 0; k < 3; k++) out[3 * i + k] = RAMP[j][k] + (RAMP[j + 1][k] - RAMP[j][k]) * f;
}

function webglAvailable() {
  try {
    const c = document.createElement("canvas");
    return !!(c.getContext("webgl2") || c.getContext("webgl"));
  } catch (e) {
    return false;
  }
}

function cloudObject(cloud) {
  const positions = decode(cloud.positions, Float32Array);
  const distance = decode(cloud.distance, Float32Array);
  const colors = new Float32Array(positions.length);
  for (let i = 0; i < distance.length; i++) {
    if (Number.isNaN(distance[i])) {
      colors.set([0.55, 0.55, 0.58], 3 * i);  // no other scan nearby
    } else {
      diverging(cloud.range > 0 ? distance[i] / cloud.range : 0, colors, i);
    }
  }
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.BufferAttribute(positions, 3));
  geometry.setAttribute("color", new THREE.BufferAttribute(colors, 3));
  const material = new THREE.PointsMaterial({ size: cloud.pointSize, vertexColors: true, sizeAttenuation: true });
  return new THREE.Points(geometry, material);
}

function meshObject(mesh, byQuality) {
  const positions = decode(mesh.positions, Float32Array);
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.BufferAttribute(positions, 3));
  geometry.setIndex(new THREE.BufferAttribute(decode(mesh.indices, Uint32Array), 1));
  geometry.computeVertexNormals();
  if (byQuality && mesh.quality) {
    const quality = decode(mesh.quality, Float32Array);
    const colors = new Float32Array(positions.length);
    for (let i = 0; i < quality.length; i++) sequential(mesh.qualityRange > 0 ? quality[i] / mesh.qualityRange : 0, colors, i);
    geometry.setAttribute("color", new THREE.BufferAttribute(colors, 3));
    return new THREE.Mesh(geometry, new THREE.MeshLambertMaterial({ vertexColors: true, side: THREE.DoubleSide }));
  }
  return new THREE.Mesh(geometry, new THREE.MeshLambertMaterial({ color: 0xc8c2b4, side: THREE.DoubleSide }));
}

function start() {
  const host = document.getElementById("s2m-view");
  const source = document.getElementById("s2m-view-data");
  if (!host || !source) return;
  if (!webglAvailable()) {
    host.textContent = "This browser cannot draw WebGL, so the 3D view is not shown.";
    return;
  }
  const data = JSON.parse(source.textContent);
  const hidden = document.body.classList.contains("nodata");
  const width = host.clientWidth || 800;
  const height = host.clientHeight || 520;
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(width, height);
  renderer.setClearColor(0xf4f4f2);
  host.appendChild(renderer.domElement);

  const scene = new THREE.Scene();
  scene.add(new THREE.AmbientLight(0xffffff, 0.9));
  const camera = new THREE.PerspectiveCamera(35, width / height, data.radius / 100, data.radius * 100);
  const light = new THREE.DirectionalLight(0xffffff, 1.8);
  camera.add(light);
  light.position.set(0.3, 0.6, 1);
  scene.add(camera);
  // The scene's "up" (data.up) points up on screen; the camera looks along -data.view.
  camera.up.fromArray(data.up);
  camera.position.fromArray(data.view).multiplyScalar(data.radius * 3.8);
  camera.lookAt(0, 0, 0);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.addEventListener("change", () => renderer.render(scene, camera));

  const views = {};
  if (!hidden) {
    if (data.cloud) views.heat = () => cloudObject(data.cloud);
    if (data.mesh) views.mesh = () => meshObject(data.mesh, false);
    if (data.mesh && data.mesh.quality) views.quality = () => meshObject(data.mesh, true);
  }
  const built = {};
  let shown = null;
  function show(name) {
    if (shown) scene.remove(shown);
    shown = null;
    if (views[name]) {
      built[name] = built[name] || views[name]();
      shown = built[name];
      scene.add(shown);
    }
    for (const b of document.querySelectorAll("[data-view]")) b.classList.toggle("on", b.dataset.view === name);
    for (const l of document.querySelectorAll("[data-legend]")) l.hidden = l.dataset.legend !== name;
    renderer.render(scene, camera);
  }
  for (const b of document.querySelectorAll("[data-view]")) b.addEventListener("click", () => show(b.dataset.view));
  show(views.heat ? "heat" : "mesh");
  document.body.dataset.viewReady = "1";
}

if (document.readyState === "loading") {
  document.addEventListener("DOMContentLoaded", start);
} else {
  start();
}
