/**
 * The demo: playback of the bundled sample tracks on the CC0 avatar, solved by manikin-l (the
 * offline network, which sees the whole track, through onnxruntime-web and the wasm limb solver;
 * live WebXR uses the real-time manikin-s), with the `direct` and `heuristic`
 * baselines side by side, the ground-truth skeleton, tracker gizmos, a live error readout and a
 * HUD. Open your own track (drag and drop or pick); download the solved motion as BVH or glTF.
 * Drop or pick your own avatar (.vrm, VRM 1.0 or 0.x, or a humanoid .glb): it replaces the CC0
 * avatar in playback and in WebXR, fitted to the person's height with its own proportions
 * (`avatar-slot.ts`).
 * Five-point mode solves the same tracks from the head, wrist and ankle positions alone
 * (manikin-5p, with direct-5p beside it), draws the five targets, and lets the mouse drag them to
 * pose the body live (`five-point.ts`).
 *
 * Each track is solved once when chosen (`Manikin.solveFrames`, the pipeline `manikin solve`
 * runs), then played back at any speed; `window.__manikinDemo` is the tests' debug hook.
 */
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import { ManikinAvatar, type AvatarLook } from '../avatar/manikin-avatar.js';
import { loadAvatar } from '../avatar/humanoid-avatar.js';
import { broughtAvatar, bundledAvatar, type DemoAvatar } from './avatar-slot.js';
import { heuristicMotion } from '../baselines/heuristic.js';
import { standingHeight } from '../body/body-model.js';
import { JOINT_COUNT, PARENTS } from '../body/skeleton.js';
import { frameErrors } from '../eval/metrics.js';
import { LimbSolver } from '../ik/limb-solver.js';
import { motionToBvh } from '../io/bvh-writer.js';
import { createManikin, type Manikin, type ManikinMode, type SolvedMotion } from '../runtime/manikin.js';
import { parseTrack, type Track } from '../tracks/track-format.js';
import { bvhToTrack, type BvhJointMapName } from '../avatar/bvh-track.js';
import { trackBody, trackFrames, trackRate } from '../tracks/track-frames.js';
import { stringifyTrack } from '../tracks/track-format.js';
import { RecordingStore } from '../tracks/recording-store.js';
import { FivePointTargets } from './five-point.js';
import { setupXR } from './xr.js';

interface TrackEntry {
  file: string;
  title: string;
  licence: string;
  attribution: string;
}
interface Solved {
  track: Track;
  mode: ManikinMode;
  motions: Record<Slot, SolvedMotion>;
  networkMs: number;
}
/** The three avatars: the mode's manikin model, its direct baseline, the heuristic rig. */
type Slot = 'main' | 'direct' | 'heuristic';
const SLOTS: readonly Slot[] = ['main', 'direct', 'heuristic'];
const OFFSET_X: Record<Slot, number> = { main: 0, direct: -1.1, heuristic: 1.1 };
const MODEL_NAMES: Record<ManikinMode, Record<Slot, string>> = {
  'three-point': { main: 'manikin-l', direct: 'direct', heuristic: 'heuristic' },
  'five-point': { main: 'manikin-5p', direct: 'direct-5p', heuristic: 'heuristic-5p' },
};
/** The slot that shows a model (by name) in the current mode. */
function slotOf(model: string): Slot {
  if (model.startsWith('heuristic')) return 'heuristic';
  return model.startsWith('direct') ? 'direct' : 'main';
}

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;
const status = (text: string, error = false) => {
  const el = $('status');
  el.textContent = text;
  el.className = error ? 'error' : '';
};

// ---------------------------------------------------------------------------------------------
// Scene.

const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(Math.min(devicePixelRatio, 2));
renderer.setSize(innerWidth, innerHeight);
renderer.shadowMap.enabled = true;
renderer.shadowMap.type = THREE.PCFSoftShadowMap;
renderer.toneMapping = THREE.ACESFilmicToneMapping;
renderer.outputColorSpace = THREE.SRGBColorSpace;
$('app').append(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(0xdfe6ee);
scene.fog = new THREE.Fog(0xdfe6ee, 7, 16);
const camera = new THREE.PerspectiveCamera(38, innerWidth / innerHeight, 0.05, 60);
camera.position.set(0.4, 1.45, 3.6);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 0.95, 0);
controls.enableDamping = true;
controls.update();

scene.add(new THREE.HemisphereLight(0xf4f7ff, 0x9a8f84, 1.6));
const sun = new THREE.DirectionalLight(0xfff4e8, 2.6);
sun.position.set(2.5, 5, 3.5);
sun.castShadow = true;
sun.shadow.mapSize.set(2048, 2048);
sun.shadow.radius = 4;
sun.shadow.camera.left = -3;
sun.shadow.camera.right = 3;
sun.shadow.camera.top = 3;
sun.shadow.camera.bottom = -3;
sun.shadow.bias = -0.0004;
// Along the surface normal too: no self-shadow acne on the curved face and limbs.
sun.shadow.normalBias = 0.02;
scene.add(sun, sun.target);
const fill = new THREE.DirectionalLight(0xdde8ff, 0.6);
fill.position.set(-3, 2, -2);
scene.add(fill);
const floor = new THREE.Mesh(new THREE.CircleGeometry(8, 64), new THREE.MeshStandardMaterial({ color: 0xc9d1d9, roughness: 0.95 }));
floor.rotation.x = -Math.PI / 2;
floor.receiveShadow = true;
const grid = new THREE.GridHelper(16, 32, 0xa9b3bd, 0xbcc5ce);
(grid.material as THREE.Material).opacity = 0.5;
(grid.material as THREE.Material).transparent = true;
scene.add(floor, grid);

// ---------------------------------------------------------------------------------------------
// Avatars, overlays.

const avatarUrl = new URL('/avatar/manikin-avatar.glb', location.href);
const avatars = {} as Record<Slot, ManikinAvatar>;
/** Each slot's colour: the mannequin's shirt (the legend's swatch), or the skin look's tint of a baseline. */
const tints: Record<Slot, number> = { main: 0xc0653f, direct: 0x8fa6c8, heuristic: 0xb7b58a };
const skinTints = {} as Record<Slot, THREE.Material>;
/** The bundled avatars' look: the clothed mannequin (default) or the CC0 mesh's skin (baselines tinted). */
function setLook(look: AvatarLook): void {
  for (const name of SLOTS) {
    const a = avatars[name];
    a.setLook(look, { shirt: tints[name] });
    if (look === 'skin' && name !== 'main') a.mesh.material = skinTints[name] ??= new THREE.MeshStandardMaterial({ color: tints[name], roughness: 0.55, metalness: 0.0 });
  }
}
for (const name of SLOTS) {
  const a = await ManikinAvatar.load(avatarUrl, { look: 'mannequin', colours: { shirt: tints[name] } });
  a.traverse((o) => {
    if ((o as THREE.Mesh).isMesh) {
      o.castShadow = true;
      o.receiveShadow = true;
    }
  });
  a.position.x = OFFSET_X[name];
  a.visible = name === 'main';
  avatars[name] = a;
  scene.add(a);
}
/** The main slot's avatar: the CC0 one, or one the user dropped (a VRM or humanoid glTF). */
let mainAvatar: DemoAvatar = bundledAvatar(avatars.main);
const brought = () => mainAvatar.object !== avatars.main;

const gtGeometry = new THREE.BufferGeometry();
gtGeometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(6 * (JOINT_COUNT - 1)), 3));
const gtLines = new THREE.LineSegments(gtGeometry, new THREE.LineBasicMaterial({ color: 0x1b9e4b, depthTest: false, transparent: true }));
gtLines.renderOrder = 2;
gtLines.frustumCulled = false;
scene.add(gtLines);
const gizmos = [0, 1, 2].map(() => {
  const g = new THREE.Group();
  g.add(new THREE.AxesHelper(0.09));
  const box = new THREE.Mesh(new THREE.BoxGeometry(0.05, 0.03, 0.07), new THREE.MeshStandardMaterial({ color: 0x333944, transparent: true, opacity: 0.65 }));
  g.add(box);
  scene.add(g);
  return g;
});

// ---------------------------------------------------------------------------------------------
// The runtime.

const modelUrl = (name: string) => new URL(`/models/${name}.onnx`, location.href);
status('loading the network and the solver...');
const offline: Record<ManikinMode, { main: Manikin; direct: Manikin }> = {
  'three-point': {
    main: await createManikin({ model: modelUrl('manikin-l'), outputTiming: 'latest' }),
    direct: await createManikin({ model: modelUrl('direct'), outputTiming: 'latest' }),
  },
  'five-point': {
    main: await createManikin({ mode: 'five-point', model: modelUrl('manikin-5p'), outputTiming: 'latest' }),
    direct: await createManikin({ mode: 'five-point', model: modelUrl('direct-5p'), outputTiming: 'latest' }),
  },
};
const heuristicSolver = await LimbSolver.load();
// The live pipelines: WebXR (display-rate solve, smooth network outputs) and dragged targets.
const live: Manikin = await createManikin({ model: modelUrl('manikin-s') });
const liveFive: Manikin = await createManikin({ mode: 'five-point', model: modelUrl('manikin-5p') });
let mode: ManikinMode = 'three-point';

async function solveTrack(track: Track): Promise<Solved> {
  if (mode === 'five-point' && !track.feet) throw new Error('this track has no feet entries: five-point mode solves from the head, hand and feet positions');
  const body = trackBody(track);
  const frames = trackFrames(track);
  const out = {} as Solved['motions'];
  const pipelines = offline[mode];
  const t0 = performance.now();
  // The main model solves the shown avatar's body (a brought avatar's proportions, the person's height).
  pipelines.main.setBody(mainAvatar.fit(body));
  out.main = await pipelines.main.solveFrames(frames);
  const t1 = performance.now();
  pipelines.direct.setBody(body);
  out.direct = await pipelines.direct.solveFrames(frames);
  out.heuristic = heuristicMotion(heuristicSolver, body, frames, 'hold', mode);
  return { track, mode, motions: out, networkMs: (t1 - t0) / Math.max(1, frames.length) };
}


/**
 * The HUD's live figures, timed in this browser on the track's first frames with the live
 * pipeline: the network step (ms; `updateAsync` on a 30 Hz track runs one step a frame, plus its
 * display solve) and the display update without the network (solver and pose, us a frame).
 */
async function timeRuntime(track: Track): Promise<{ networkMs: number; solverUs: number }> {
  const frames = trackFrames(track);
  const half = Math.min(60, Math.floor(frames.length / 2));
  const pipeline = mode === 'five-point' ? liveFive : live;
  const own = pipeline.body; // the WebXR user's (default or calibrated): restored below
  pipeline.setBody(trackBody(track));
  pipeline.reset();
  let t = performance.now();
  for (let i = 0; i < half; i++) await pipeline.updateAsync(frames[i]!);
  const networkMs = (performance.now() - t) / Math.max(1, half);
  t = performance.now();
  for (let i = half; i < 2 * half; i++) pipeline.update(frames[i]!, { network: false });
  const solverUs = (1000 * (performance.now() - t)) / Math.max(1, half);
  pipeline.setBody(own);
  pipeline.reset();
  return { networkMs, solverUs };
}

// ---------------------------------------------------------------------------------------------
// Playback state and UI.

let current: Solved | null = null;
let playing = true;
let time = 0;
let speed = 1;
let frameIndex = 0;
const show = { baselines: false, groundTruth: true, trackers: true };

function duration(): number {
  const t = current!.track.times;
  return t[t.length - 1]! - t[0]!;
}

function frameAt(t: number): number {
  const times = current!.track.times;
  const target = times[0]! + t;
  let lo = 0;
  let hi = times.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (times[mid]! <= target) lo = mid;
    else hi = mid - 1;
  }
  return lo;
}

const pose = { rootPosition: new Float64Array(3), localRotations: new Float64Array(88) };
/** A pose the tests hold on the main avatar (`__manikinDemo.posed`), or null. */
let heldPose: { rootPosition: Float64Array; localRotations: Float64Array } | null = null;
/** The view before the held pose, restored after it. */
let heldView: { camera: THREE.Vector3; target: THREE.Vector3 } | null = null;
function showFrame(i: number): void {
  if (!current || heldPose) return;
  frameIndex = i;
  for (const name of SLOTS) {
    if (name === 'main' && targets.posing) continue; // the live pose is on it
    const m = current.motions[name];
    pose.rootPosition.set(m.rootPositions.subarray(3 * i, 3 * i + 3));
    pose.localRotations.set(m.localRotations.subarray(88 * i, 88 * i + 88));
    if (name === 'main' && brought()) mainAvatar.applyPose(pose);
    else avatars[name].applyPose(pose);
    avatars[name].visible = name === 'main' ? !brought() || targets.posing : show.baselines && !targets.posing;
  }
  mainAvatar.object.visible = !targets.posing || !brought();
  targets.group.visible = current.mode === 'five-point' && (show.trackers || targets.posing);
  if (current.mode === 'five-point' && !targets.posing) targets.showTrackFrame(current.track, i);
  const gt = current.track.groundTruth;
  gtLines.visible = show.groundTruth && !!gt && !targets.posing;
  if (gt) {
    const p = gtGeometry.attributes.position!.array as Float32Array;
    for (let j = 1; j < JOINT_COUNT; j++) {
      const q = PARENTS[j]!;
      for (let k = 0; k < 3; k++) {
        p[6 * (j - 1) + k] = gt.positions[66 * i + 3 * j + k]!;
        p[6 * (j - 1) + 3 + k] = gt.positions[66 * i + 3 * q + k]!;
      }
    }
    gtGeometry.attributes.position!.needsUpdate = true;
  }
  (['head', 'left', 'right'] as const).forEach((k, g) => {
    const t = current!.track[k];
    gizmos[g]!.visible = show.trackers && current!.mode === 'three-point';
    gizmos[g]!.position.fromArray(t.positions, 3 * i);
    gizmos[g]!.quaternion.fromArray(t.rotations, 4 * i);
  });
  // Error readout against the ground truth, this frame.
  if (targets.posing) $('error').textContent = 'posing: drag the five targets';
  else if (gt) {
    const parts: string[] = [];
    for (const slot of show.baselines ? SLOTS : (['main'] as const)) {
      const name = MODEL_NAMES[current.mode][slot];
      const e = frameErrors(current.motions[slot].worldPositions, gt.positions, i);
      parts.push(`${name}: MPJPE ${(100 * e.mpjpe).toFixed(1)} cm, H-PE ${(100 * e.handPe).toFixed(2)} cm`);
    }
    $('error').textContent = parts.join('\n');
  } else $('error').textContent = 'no ground truth in this track';
  ($('scrub') as HTMLInputElement).value = String(time / Math.max(duration(), 1e-9));
}

async function useTrack(track: Track, label: string, licence: string): Promise<void> {
  status(`solving ${label}...`);
  const solved = await solveTrack(track);
  // The avatars take the track's body (bone lengths), as the solver did (a brought avatar was fitted by solveTrack).
  for (const name of SLOTS) if (name !== 'main' || !brought()) avatars[name].setBody(trackBody(track));
  liveFive.setBody(trackBody(track));
  if (targets.posing) setPosing(false);
  $('legend-main').textContent = MODEL_NAMES[mode].main;
  $('legend-direct').textContent = MODEL_NAMES[mode].direct;
  $('legend-heuristic').textContent = MODEL_NAMES[mode].heuristic;
  current = solved;
  followInit = false;
  time = 0;
  $('licence').textContent = licence;
  status(`${label}: ${track.frames} frames at ${trackRate(track).toFixed(0)} fps`);
  const timing = await timeRuntime(track);
  $('hud-solve').textContent = `live ${live.network.info.name}: network ${timing.networkMs.toFixed(2)} ms/step, solver ${timing.solverUs.toFixed(0)} us/frame\noffline solve (${MODEL_NAMES[mode].main}) ${solved.networkMs.toFixed(2)} ms/frame`;
  showFrame(0);
}

const index = (await (await fetch('/tracks/index.json')).json()) as { tracks: TrackEntry[] };
const picker = $('picker') as HTMLSelectElement;
for (const t of index.tracks) picker.append(new Option(t.title, t.file));
async function pick(file: string): Promise<void> {
  const entry = index.tracks.find((t) => t.file === file)!;
  const track = parseTrack(await (await fetch(`/tracks/${file}`)).text());
  await useTrack(track, entry.title, `${entry.licence}: ${entry.attribution}`);
}
picker.onchange = () => void pick(picker.value);
$('play').onclick = () => {
  playing = !playing;
  $('play').textContent = playing ? 'Pause' : 'Play';
};
($('scrub') as HTMLInputElement).oninput = (e) => {
  if (!current) return;
  time = Number((e.target as HTMLInputElement).value) * duration();
  showFrame(frameAt(time));
};
($('speed') as HTMLSelectElement).onchange = (e) => void (speed = Number((e.target as HTMLSelectElement).value));
for (const key of Object.keys(show) as (keyof typeof show)[]) {
  const box = $(`show-${key}`) as HTMLInputElement;
  box.checked = show[key];
  box.onchange = () => {
    show[key] = box.checked;
    showFrame(frameIndex);
  };
}

/** What the status line calls the current track (as setMode does). */
function trackLabel(): string {
  return index.tracks.find((t) => t.file === picker.value)?.title ?? current?.track.source.name ?? '';
}

// Bring your own avatar: a dropped or picked .vrm (VRM 1.0 or 0.x) or humanoid .glb.
async function openAvatar(file: File): Promise<void> {
  status(`loading ${file.name}...`);
  const a = await loadAvatar(await file.arrayBuffer());
  a.traverse((o) => {
    if ((o as THREE.Mesh).isMesh) {
      o.castShadow = true;
      o.receiveShadow = true;
    }
  });
  if (brought()) scene.remove(mainAvatar.object);
  mainAvatar = broughtAvatar(a, file.name);
  scene.add(a);
  let option = lookSelect.querySelector<HTMLOptionElement>('option[value="brought"]');
  if (!option) lookSelect.append((option = new Option('', 'brought')));
  option.textContent = file.name;
  lookSelect.value = 'brought';
  if (current) await useTrack(current.track, trackLabel(), $('licence').textContent ?? '');
  status(`${mainAvatar.label}: ${standingHeight(a.body).toFixed(2)} m, driven by ${MODEL_NAMES[mode].main}`);
}

// The Look menu: the bundled avatar as a mannequin or in its skin, or the brought avatar (its
// option appears when one is opened); choosing a look brings the bundled avatar back.
const lookSelect = $('look') as HTMLSelectElement;
lookSelect.onchange = async () => {
  const v = lookSelect.value;
  if (v === 'brought') return;
  setLook(v as AvatarLook);
  if (brought()) {
    scene.remove(mainAvatar.object);
    mainAvatar = bundledAvatar(avatars.main);
    lookSelect.querySelector('option[value="brought"]')?.remove();
    if (current) await useTrack(current.track, trackLabel(), $('licence').textContent ?? '');
  }
};

// Open your own track or avatar: drop it on the page or pick it.
async function openFile(file: File): Promise<void> {
  try {
    if (/\.(vrm|glb|gltf)$/i.test(file.name)) return await openAvatar(file);
    const text = await file.text();
    if (/\.bvh$/i.test(file.name)) {
      const jointMap = ($('bvh-map') as HTMLSelectElement).value as BvhJointMapName | 'auto';
      const track = bvhToTrack(text, { jointMap, name: file.name });
      await useTrack(track, track.source.name, `${track.licence.id}: ${track.licence.attribution}`);
      return;
    }
    const track = parseTrack(text);
    await useTrack(track, file.name, `${track.licence.id}: ${track.licence.attribution ?? ''}`);
  } catch (e) {
    status(`${file.name}: ${(e as Error).message}`, true);
  }
}
addEventListener('dragover', (e) => e.preventDefault());
addEventListener('drop', (e) => {
  e.preventDefault();
  const f = e.dataTransfer?.files[0];
  if (f) void openFile(f);
});
($('open') as HTMLInputElement).onchange = (e) => {
  const f = (e.target as HTMLInputElement).files?.[0];
  if (f) void openFile(f);
};

function download(name: string, data: BlobPart, type: string): void {
  const a = document.createElement('a');
  a.href = URL.createObjectURL(new Blob([data], { type }));
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}
$('download-bvh').onclick = () => {
  if (!current) return;
  const m = current.motions.main;
  const t = current.track;
  download('manikin-motion.bvh', motionToBvh(trackBody(t), { frames: t.frames, fps: trackRate(t), rootPositions: m.rootPositions, localRotations: m.localRotations }), 'text/plain');
};
$('download-glb').onclick = async () => {
  if (!current) return;
  const { motionToGlb } = await import('../io/gltf-writer.js');
  const m = current.motions.main;
  const t = current.track;
  const glb = await motionToGlb(trackBody(t), { frames: t.frames, times: t.times, rootPositions: m.rootPositions, localRotations: m.localRotations }, avatarUrl);
  download('manikin-motion.glb', glb, 'model/gltf-binary');
};

// Five-point mode: the same tracks from head, hand and feet positions; the targets dragged live.
const targets = new FivePointTargets(camera, renderer.domElement, controls, liveFive, avatars.main);
scene.add(targets.group);
const modeSelect = $('mode') as HTMLSelectElement;
async function setMode(m: ManikinMode): Promise<void> {
  const before = mode;
  mode = m;
  modeSelect.value = m;
  $('five-point-row').hidden = m !== 'five-point';
  if (!current) return;
  try {
    await useTrack(current.track, trackLabel(), $('licence').textContent ?? '');
  } catch (e) {
    mode = before;
    modeSelect.value = before;
    $('five-point-row').hidden = before !== 'five-point';
    status((e as Error).message, true);
  }
}
modeSelect.onchange = () => void setMode(modeSelect.value as ManikinMode);
/** The live pose's last reason shown (the status line changes only when it does). */
let posingReason: string | null | undefined;
function setPosing(on: boolean): void {
  if (on && current?.mode !== 'five-point') return;
  targets.setPosing(on);
  posingReason = undefined;
  $('drag-targets').textContent = on ? 'Back to playback' : 'Drag the targets';
  if (on) {
    playing = false;
    $('play').textContent = 'Play';
  }
  showFrame(frameIndex);
}
$('drag-targets').onclick = () => setPosing(!targets.posing);

// ---------------------------------------------------------------------------------------------
// Frame loop.

const follow = new THREE.Vector3();
let followInit = false;
let lastT = performance.now();
let fpsFrames = 0;
let fpsT = lastT;
const xrMode = await setupXR(renderer, scene, live, () => mainAvatar, status);
const xrFrameHook = (renderer.xr as unknown as { manikinOnFrame: (t: number, f: XRFrame | undefined) => boolean }).manikinOnFrame;
const enterButton = $('enter-vr') as HTMLButtonElement;
enterButton.disabled = !xrMode.supported;
enterButton.textContent = xrMode.supported ? 'Enter VR' : 'VR not available';
enterButton.onclick = () => void xrMode.enter().catch((e: Error) => status(e.message, true));
let recordedTrack: Track | null = null;
$('record').onclick = () => {
  if ($('record').textContent === 'Record') {
    xrMode.startRecording();
    $('record').textContent = 'Stop';
    return;
  }
  $('record').textContent = 'Record';
  recordedTrack = xrMode.stopRecording();
  if (!recordedTrack) return status('nothing recorded (record while in VR)', true);
  download('manikin-recording.track.json', stringifyTrack(recordedTrack), 'application/json');
  void useTrack(recordedTrack, 'your recording', 'CC0-1.0: recorded with the manikin-web demo');
};
$('calibrate').onclick = () => status(xrMode.calibrate());

// A recording that never reached "Stop" (a crash, a closed tab, a headset taken off) was saved
// as it went: offer it back.
async function offerUnfinishedRecording(): Promise<void> {
  let store: RecordingStore;
  try {
    store = await RecordingStore.open();
  } catch {
    return; // no IndexedDB: nothing was saved either
  }
  const [last] = (await store.unfinished()).slice(-1);
  if (!last) return;
  const row = $('recover-row');
  row.hidden = false;
  status(`an unfinished recording was saved (${last.frames} frames, ${last.seconds.toFixed(1)} s, ${new Date(last.started).toLocaleString()}): recover or discard it`);
  $('recover').onclick = async () => {
    row.hidden = true;
    recordedTrack = await store.restore(last.id);
    download('manikin-recording.track.json', stringifyTrack(recordedTrack), 'application/json');
    await store.finish(last.id);
    void useTrack(recordedTrack, 'your recovered recording', 'CC0-1.0: recorded with the manikin-web demo');
  };
  $('discard').onclick = async () => {
    row.hidden = true;
    await store.finish(last.id);
    status('the unfinished recording was discarded');
  };
}

let inXR = false;
renderer.setAnimationLoop((xrTime: number, xrFrame?: XRFrame) => {
  const now = performance.now();
  if (xrFrameHook(xrTime, xrFrame)) {
    // In VR the user's own body only (the live manikin-s): no playback overlays or baselines.
    if (!inXR) {
      inXR = true;
      $('legend-main').textContent = `${live.network.info.name} (live)`;
    }
    for (const g of gizmos) g.visible = false;
    gtLines.visible = false;
    avatars.direct.visible = false;
    avatars.heuristic.visible = false;
    renderer.render(scene, camera);
    lastT = now;
    return;
  }
  if (inXR) {
    inXR = false;
    $('legend-main').textContent = MODEL_NAMES[mode].main;
  }
  const dt = (now - lastT) / 1000;
  lastT = now;
  mainAvatar.update(dt);
  if (targets.posing) {
    const reason = targets.pose(dt);
    if (reason !== posingReason) {
      posingReason = reason;
      status(reason ? `posing: ${reason}` : 'posing: drag a target (the hands and feet follow it)', reason !== null);
    }
  } else if (current && playing) {
    time = (time + dt * speed) % Math.max(duration(), 1e-9);
    showFrame(frameAt(time));
  }
  // The camera follows the body (the target glides to the pelvis; the view keeps its angle).
  if (current && !targets.posing && !heldPose) {
    const p = current.motions.main.rootPositions;
    follow.set(p[3 * frameIndex]!, 0.95, p[3 * frameIndex + 2]!);
    if (!followInit) {
      camera.position.add(follow.clone().sub(controls.target));
      controls.target.copy(follow);
      followInit = true;
    }
    const step = follow.clone().sub(controls.target).multiplyScalar(Math.min(1, 4 * dt));
    controls.target.add(step);
    camera.position.add(step);
    sun.position.set(controls.target.x + 2.5, 5, controls.target.z + 3.5);
    sun.target.position.copy(controls.target);
  }
  controls.update();
  renderer.render(scene, camera);
  fpsFrames++;
  if (now - fpsT > 500) {
    $('hud-fps').textContent = `${((1000 * fpsFrames) / (now - fpsT)).toFixed(0)} fps`;
    fpsFrames = 0;
    fpsT = now;
  }
});
addEventListener('resize', () => {
  camera.aspect = innerWidth / innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(innerWidth, innerHeight);
});

await pick(index.tracks[0]!.file);
await offerUnfinishedRecording();

// The tests' debug hook.
declare global {
  interface Window {
    __manikinDemo?: unknown;
  }
}
window.__manikinDemo = {
  ready: true,
  tracks: index.tracks.map((t) => t.file),
  pick,
  pause: () => {
    playing = false;
  },
  /** World joint positions (22 x 3) of a model (by name, of the current mode) at frame i of the current track. */
  positions: (model: string, i: number) => Array.from(current!.motions[slotOf(model)].worldPositions.subarray(66 * i, 66 * i + 66)),
  /** World joint positions of the shown avatar's bones (what is rendered). */
  rendered: (model: string, i: number) => {
    showFrame(i);
    const slot = slotOf(model);
    const a = slot === 'main' ? mainAvatar : bundledAvatar(avatars[slot]);
    const x = a.object.position.x;
    return a.jointPositions().map((v, k) => (k % 3 === 0 ? v - x : v));
  },
  /**
   * Hold the bundled avatar in a pose (22 x 4 local rotations, the root position, the camera's
   * offset from it; playback paused) and return its skinned vertex positions and its joints
   * (world, x y z each), as drawn: the crouch test's measurement. `null` pose: back to playback.
   */
  posed: (local: number[] | null, root: number[] = [0, 0.95, 0], view: number[] = [1.2, 0.4, 1.6]) => {
    playing = false;
    if (!local) {
      if (heldView) {
        camera.position.copy(heldView.camera);
        controls.target.copy(heldView.target);
        controls.update();
      }
      heldPose = heldView = null;
      showFrame(frameIndex);
      return { vertices: [], joints: [] };
    }
    heldView ??= { camera: camera.position.clone(), target: controls.target.clone() };
    heldPose = { rootPosition: Float64Array.from(root), localRotations: Float64Array.from(local) };
    for (const g of gizmos) g.visible = false;
    gtLines.visible = false;
    // The camera looks at the root (or at height view[3]) from the root plus the offset view[0..2].
    const ty = view[3] ?? root[1]!;
    controls.target.set(root[0]!, ty, root[2]!);
    camera.position.set(root[0]! + view[0]!, ty + view[1]!, root[2]! + view[2]!);
    controls.update();
    avatars.main.applyPose(heldPose);
    avatars.main.visible = true;
    mainAvatar.object.visible = mainAvatar.object === avatars.main;
    avatars.main.updateMatrixWorld(true);
    const mesh = avatars.main.mesh;
    const v = new THREE.Vector3();
    const vertices = new Array<number>(3 * mesh.geometry.attributes.position!.count);
    for (let i = 0; i < vertices.length / 3; i++) {
      mesh.getVertexPosition(i, v).applyMatrix4(mesh.matrixWorld);
      vertices[3 * i] = v.x;
      vertices[3 * i + 1] = v.y;
      vertices[3 * i + 2] = v.z;
    }
    return { vertices, joints: bundledAvatar(avatars.main).jointPositions() };
  },
  /** The main avatar's label (the CC0 avatar, or the brought file's name and kind). */
  avatar: () => mainAvatar.label,
  mode: () => mode,
  setMode: (m: ManikinMode) => setMode(m),
  fivePoint: {
    /** Start or stop dragging the targets. */
    setPosing: (on: boolean) => setPosing(on),
    /** The five targets' world positions (5 x 3). */
    targets: () => targets.spheres.flatMap((s) => s.position.toArray()),
    /** Where target k is on the page (CSS pixels). */
    screen: (k: number) => {
      const v = targets.spheres[k]!.position.clone().project(camera);
      const r = renderer.domElement.getBoundingClientRect();
      return [r.left + ((v.x + 1) / 2) * r.width, r.top + ((1 - v.y) / 2) * r.height];
    },
    /** The live pose's world joint positions (22 x 3) and whether its last frame was used. */
    pose: () => ({ positions: Array.from(liveFive.pose.worldPositions), accepted: liveFive.pose.accepted, reason: liveFive.pose.reason, valid: liveFive.pose.valid }),
  },
  frames: () => current?.track.frames ?? 0,
  status: () => $('status').textContent,
  xr: {
    supported: xrMode.supported,
    device: xrMode.device,
    enter: () => xrMode.enter(),
    calibrate: () => xrMode.calibrate(),
    last: () => xrMode.last(),
    record: () => $('record').click(),
    recordingFrames: () => xrMode.recordingFrames(),
    recorded: () => (recordedTrack ? stringifyTrack(recordedTrack) : null),
  },
};

// `npm run bench -- --env chromium` opens this page with ?bench=<names>: playback pauses and the
// benchmarks run here, on the demo's own bundle, assets and render loop (bench/browser-entry.ts;
// a chunk of its own, loaded only then).
const benchNames = new URLSearchParams(location.search).get('bench');
if (benchNames !== null) {
  playing = false;
  await import('../../bench/browser-entry.js');
}
