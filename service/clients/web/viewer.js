// mocapd's live 3D viewer. Connects to ws://<this page's host>/ws and draws what arrives
// (docs/protocol.md, "Viewer WebSocket"): every subject's skeleton from the joint positions
// the server computes, coloured by joint confidence; the cameras as frusta; per subject its
// state, fps and end-to-end latency; per camera what arrives; a plot of the latency. Subjects
// come ("skeleton" then "subject" appeared) and go ("subject" lost, or no longer in "info"'s
// subjects): a lost one's skeleton, figures and panel row are removed.
//
// For tests and scripts: window.mocapViewer = {framesReceived, subjects: {name: [[x,y,z], ...]},
// fps: {name: frames/s}, views: [names drawn], connected, info, status, receive(message)}.
// Positions in metres, world Y up, as sent; receive handles a message as if it had arrived.
import * as THREE from 'three';
import { OrbitControls } from './OrbitControls.js';

const state = {
  framesReceived: 0,
  subjects: {},
  fps: {},
  connected: false,
  info: null,
  status: null,
};
window.mocapViewer = state;
Object.defineProperty(state, 'views', { get: () => [...views.keys()], enumerable: true });

const kPlotSeconds = 10;
const kFrustumDepthM = 0.5;

// ---------------------------------------------------------------- the scene
const container = document.getElementById('scene');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
container.appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(0x16181d);
const camera = new THREE.PerspectiveCamera(50, window.innerWidth / window.innerHeight, 0.01, 200);
camera.position.set(3.2, 2.4, 4.2);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 0.9, 0);
controls.enableDamping = true;
controls.update();

const grid = new THREE.GridHelper(10, 20, 0x4a5160, 0x2c313b);
scene.add(grid);
scene.add(new THREE.AxesHelper(0.3));
scene.add(new THREE.HemisphereLight(0xffffff, 0x303040, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.2);
sun.position.set(3, 6, 2);
scene.add(sun);

window.addEventListener('resize', () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});

// Confidence 0 -> red, 0.5 -> yellow, 1 -> green.
function confidenceColour(c, out) {
  const v = Math.min(1, Math.max(0, Number.isFinite(c) ? c : 0));
  return out.setHSL(v / 3, 0.75, 0.52);
}

// One subject: joints as instanced spheres, bones as line segments to the parent.
class SubjectView {
  constructor(name, joints) {
    this.name = name;
    this.parents = joints.map((j) => j.parent);
    this.group = new THREE.Group();
    const n = joints.length;
    const sphere = new THREE.SphereGeometry(0.03, 12, 8);
    const material = new THREE.MeshStandardMaterial({ roughness: 0.5 });
    this.joints = new THREE.InstancedMesh(sphere, material, n);
    this.joints.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
    const white = new THREE.Color(1, 1, 1);
    for (let j = 0; j < n; ++j) this.joints.setColorAt(j, white);
    this.bones = [];
    // Bones between rigid joints; a translating joint (the hips under a floor-level root) hangs
    // free of its parent.
    for (let j = 0; j < n; ++j)
      if (this.parents[j] >= 0 && !joints[j].translating) this.bones.push([this.parents[j], j]);
    const bonePositions = new Float32Array(this.bones.length * 6);
    const boneColours = new Float32Array(this.bones.length * 6);
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(bonePositions, 3).setUsage(THREE.DynamicDrawUsage));
    geometry.setAttribute('color', new THREE.BufferAttribute(boneColours, 3).setUsage(THREE.DynamicDrawUsage));
    this.lines = new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({ vertexColors: true }));
    this.lines.frustumCulled = false;
    this.joints.frustumCulled = false;
    this.group.add(this.lines, this.joints);
    scene.add(this.group);
    this.matrix = new THREE.Matrix4();
    this.colour = new THREE.Color();
  }

  update(positions, confidence) {
    if (positions.length !== this.parents.length) return;
    for (let j = 0; j < positions.length; ++j) {
      const p = positions[j];
      this.matrix.makeTranslation(p[0], p[1], p[2]);
      this.joints.setMatrixAt(j, this.matrix);
      this.joints.setColorAt(j, confidenceColour(confidence[j] ?? 1, this.colour));
    }
    this.joints.instanceMatrix.needsUpdate = true;
    if (this.joints.instanceColor) this.joints.instanceColor.needsUpdate = true;
    const pos = this.lines.geometry.attributes.position;
    const col = this.lines.geometry.attributes.color;
    this.bones.forEach(([a, b], i) => {
      pos.setXYZ(2 * i, ...positions[a]);
      pos.setXYZ(2 * i + 1, ...positions[b]);
      confidenceColour(confidence[a] ?? 1, this.colour);
      col.setXYZ(2 * i, this.colour.r, this.colour.g, this.colour.b);
      confidenceColour(confidence[b] ?? 1, this.colour);
      col.setXYZ(2 * i + 1, this.colour.r, this.colour.g, this.colour.b);
    });
    pos.needsUpdate = true;
    col.needsUpdate = true;
  }

  dispose() {
    scene.remove(this.group);
    this.joints.geometry.dispose();
    this.lines.geometry.dispose();
  }
}

const views = new Map();  // subject -> SubjectView
let cameraGroup = null;
let framedOnce = false;

// Frusta from the calibration: apex at the camera centre, the image's corners at a fixed depth
// (OpenCV camera axes: +Z forward, +Y down), turned into the world by rotation and position.
function showCameras(cameras) {
  if (cameraGroup) scene.remove(cameraGroup);
  cameraGroup = new THREE.Group();
  const vertices = [];
  for (const c of cameras) {
    const q = new THREE.Quaternion(c.rotation[0], c.rotation[1], c.rotation[2], c.rotation[3]);
    const centre = new THREE.Vector3(...c.position_m);
    const d = kFrustumDepthM;
    const corners = [[0, 0], [c.width, 0], [c.width, c.height], [0, c.height]].map(([u, v]) =>
      new THREE.Vector3(((u - c.cx) / c.fx) * d, ((v - c.cy) / c.fy) * d, d).applyQuaternion(q).add(centre));
    for (let i = 0; i < 4; ++i) {
      vertices.push(centre, corners[i], corners[i], corners[(i + 1) % 4]);
    }
    // A tick on the image's top edge says which way is up.
    const top = corners[0].clone().add(corners[1]).multiplyScalar(0.5);
    const up = new THREE.Vector3(0, -0.06, 0).applyQuaternion(q).add(top);
    vertices.push(top, up);
  }
  const geometry = new THREE.BufferGeometry().setFromPoints(vertices);
  cameraGroup.add(new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({ color: 0x7fa7e0 })));
  scene.add(cameraGroup);
  if (cameras.length && !framedOnce) {
    // Frame the rig: the orbit turns about the middle of the cameras' ring, seen from outside.
    const centre = new THREE.Vector3();
    for (const c of cameras) centre.add(new THREE.Vector3(...c.position_m));
    centre.divideScalar(cameras.length);
    const radius = Math.max(1.5, ...cameras.map((c) => Math.hypot(c.position_m[0] - centre.x, c.position_m[2] - centre.z)));
    controls.target.set(centre.x, 0.9, centre.z);
    camera.position.set(centre.x + 0.5 * radius, 0.4 * radius + 0.9, centre.z + 0.65 * radius);
    controls.update();
    framedOnce = true;
  }
}

// ---------------------------------------------------------------- per-subject figures
const subjectStats = new Map();  // name -> {times: [ms], tracking, latency, views}
const latencySamples = [];       // [receive ms, end-to-end latency ms]

function onFrame(frame) {
  const now = performance.now();
  const wallNow = Date.now();
  state.framesReceived += 1;
  // End to end: the server's pipeline latency (last camera frame in -> published) plus the
  // time on the way here (the server's clock and this one: the same machine, or synced).
  const network = Math.max(0, wallNow - frame.publish_time_ns / 1e6);
  const latency = (frame.pipeline_latency_ms ?? 0) + network;
  latencySamples.push([now, latency]);
  while (latencySamples.length && latencySamples[0][0] < now - kPlotSeconds * 1000) latencySamples.shift();
  for (const s of frame.subjects) {
    if (s.positions_m.length) state.subjects[s.name] = s.positions_m;
    let st = subjectStats.get(s.name);
    if (!st) subjectStats.set(s.name, (st = { times: [] }));
    st.times.push(now);
    while (st.times.length && st.times[0] < now - 1000) st.times.shift();
    st.tracking = s.tracking;
    st.latency = latency;
    st.views = s.views;
    state.fps[s.name] = st.times.length;
    const view = views.get(s.name);
    if (view && s.positions_m.length) {
      view.update(s.positions_m, s.confidence);
      if (!framedOnce) {
        // Aim the orbit at the first subject's root once.
        const r = s.positions_m[0];
        controls.target.set(r[0], Math.max(0.8, r[1]), r[2]);
        camera.position.set(r[0] + 3.2, 2.4, r[2] + 4.2);
        controls.update();
        framedOnce = true;
      }
    }
  }
}

function onSkeleton(message) {
  const old = views.get(message.subject);
  if (old) old.dispose();
  views.set(message.subject, new SubjectView(message.subject, message.joints));
}

// A subject that is tracked no more: its skeleton leaves the scene, its row the panel.
function removeSubject(name) {
  const view = views.get(name);
  if (view) view.dispose();
  views.delete(name);
  subjectStats.delete(name);
  delete state.subjects[name];
  delete state.fps[name];
}

function onSubject(message) {
  if (message.event === 'lost') removeSubject(message.subject);
}

// ---------------------------------------------------------------- panels
const subjectsBody = document.querySelector('#subjects tbody');
const camerasBody = document.querySelector('#cameras tbody');
const connectionLabel = document.getElementById('connection');
const serverLabel = document.getElementById('server');
let previousCameraCounts = new Map();  // name -> [frames_received, uptime_s]
const cameraRates = new Map();

function cell(text, cls) {
  const td = document.createElement('td');
  td.textContent = text;
  if (cls) td.className = cls;
  return td;
}

function renderPanels() {
  subjectsBody.replaceChildren();
  const now = performance.now();
  for (const [name, st] of subjectStats) {
    while (st.times.length && st.times[0] < now - 1000) st.times.shift();
    state.fps[name] = st.times.length;
    const tr = document.createElement('tr');
    tr.append(cell(name), cell(st.tracking ?? '', st.tracking), cell(String(st.times.length), 'num'),
              cell(st.latency !== undefined ? `${st.latency.toFixed(1)} ms` : '', 'num'),
              cell(String(st.views ?? ''), 'num'));
    subjectsBody.append(tr);
  }
  camerasBody.replaceChildren();
  for (const c of state.status?.cameras ?? []) {
    const tr = document.createElement('tr');
    const rate = cameraRates.get(c.name);
    tr.append(cell(c.name), cell(c.active ? 'active' : 'inactive', c.active ? 'ok' : 'lost'),
              cell(rate !== undefined ? rate.toFixed(1) : '', 'num'),
              cell(String(c.frames_received), 'num'),
              cell(c.last_frame_age_ms < 0 ? 'never' : `${c.last_frame_age_ms.toFixed(0)} ms`, 'num'));
    camerasBody.append(tr);
  }
}

function onStatus(status) {
  state.status = status;
  const next = new Map();
  for (const c of status.cameras) {
    const prev = previousCameraCounts.get(c.name);
    if (prev && status.uptime_s > prev[1])
      cameraRates.set(c.name, (c.frames_received - prev[0]) / (status.uptime_s - prev[1]));
    next.set(c.name, [c.frames_received, status.uptime_s]);
  }
  previousCameraCounts = next;
}

function onInfo(info) {
  state.info = info;
  // The subjects tracked now: anything else was lost (perhaps while this page was away).
  const tracked = new Set(info.subjects ?? []);
  for (const name of new Set([...views.keys(), ...subjectStats.keys()]))
    if (!tracked.has(name)) removeSubject(name);
  serverLabel.textContent = `${info.source}, ${info.frame_rate_hz.toFixed(0)} fps, filter ${info.filter}` +
    ` (lookahead ${info.lookahead_frames}), instance ${info.instance_id}`;
}

const plot = document.getElementById('plot');
const plotContext = plot.getContext('2d');
const latencyNow = document.getElementById('latency-now');

function drawPlot() {
  const g = plotContext;
  const w = plot.width, h = plot.height;
  g.clearRect(0, 0, w, h);
  const now = performance.now();
  // Scaled to the 98th percentile: a rare spike runs off the top instead of flattening the rest.
  const sorted = latencySamples.map((s) => s[1]).sort((a, b) => a - b);
  const maxMs = Math.max(20, 1.25 * (sorted[Math.floor(0.98 * (sorted.length - 1))] ?? 0));
  g.strokeStyle = '#2e333d';
  g.fillStyle = '#9aa3b2';
  g.font = '10px system-ui';
  for (const ms of [0, maxMs / 2, maxMs]) {
    const y = h - 12 - (ms / maxMs) * (h - 16);
    g.beginPath(); g.moveTo(30, y); g.lineTo(w, y); g.stroke();
    g.fillText(`${ms.toFixed(0)}`, 2, y + 3);
  }
  g.fillText('-10 s', 30, h - 1);
  g.fillText('now', w - 20, h - 1);
  g.strokeStyle = '#6fd17a';
  g.beginPath();
  latencySamples.forEach(([t, ms], i) => {
    const x = 30 + ((t - (now - kPlotSeconds * 1000)) / (kPlotSeconds * 1000)) * (w - 30);
    const y = h - 12 - (Math.min(ms, maxMs) / maxMs) * (h - 16);
    if (i === 0) g.moveTo(x, y); else g.lineTo(x, y);
  });
  g.stroke();
  const last = latencySamples[latencySamples.length - 1];
  latencyNow.textContent = last ? `(${last[1].toFixed(1)} ms)` : '';
}

// ---------------------------------------------------------------- the connection
function handleMessage(message) {
  switch (message.type) {
    case 'frame': onFrame(message); break;
    case 'skeleton': onSkeleton(message); break;
    case 'subject': onSubject(message); break;
    case 'cameras': showCameras(message.cameras); break;
    case 'info': onInfo(message); break;
    case 'status': onStatus(message); break;
    default: break;
  }
}
state.receive = handleMessage;

function connect() {
  const socket = new WebSocket(`ws://${location.host}/ws`);
  socket.onopen = () => {
    state.connected = true;
    connectionLabel.textContent = 'live';
    connectionLabel.className = 'ok';
  };
  socket.onclose = () => {
    state.connected = false;
    connectionLabel.textContent = 'disconnected';
    connectionLabel.className = 'off';
    setTimeout(connect, 1000);
  };
  socket.onmessage = (event) => {
    let message;
    try {
      message = JSON.parse(event.data);
    } catch {
      return;
    }
    handleMessage(message);
  };
  state.socket = socket;
}

// Connects once the first picture is drawn (shaders compiled): frames that queue while the
// page starts would otherwise show as a latency spike.
let lastPanels = 0;
function animate(now) {
  requestAnimationFrame(animate);
  controls.update();
  renderer.render(scene, camera);
  if (!state.socket) connect();
  if (now - lastPanels > 250) {
    renderPanels();
    drawPlot();
    lastPanels = now;
  }
}
requestAnimationFrame(animate);
