/**
 * A first demo of the kinematic core: a stick figure whose hands follow two moving targets and
 * whose feet stay planted, posed every frame by the wasm limb solver (torso at rest). The full
 * demo (network, skinned avatar, tracks, WebXR) replaces this page in later issues.
 */
import * as THREE from 'three';
import { BodyInput, BodyResult, LIMB_JOINTS, LimbSolver, LimbState, PARENTS, createBody } from '../index.js';

const app = document.getElementById('app')!;
const hud = document.createElement('pre');
hud.style.cssText = 'position:fixed;left:12px;top:8px;margin:0;font:13px/1.4 monospace;color:#223;background:#fffc;padding:6px 8px;border-radius:4px';
document.body.style.margin = '0';
app.append(hud);

const renderer = new THREE.WebGLRenderer({ antialias: true });
renderer.setPixelRatio(Math.min(devicePixelRatio, 2));
renderer.setSize(innerWidth, innerHeight);
renderer.shadowMap.enabled = true;
app.append(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(0xe8edf2);
const camera = new THREE.PerspectiveCamera(40, innerWidth / innerHeight, 0.05, 50);
camera.position.set(0.9, 1.35, 2.9);
camera.lookAt(0, 0.95, 0);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8090a0, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 2);
sun.position.set(2, 4, 3);
sun.castShadow = true;
scene.add(sun);
const floor = new THREE.Mesh(new THREE.PlaneGeometry(8, 8), new THREE.MeshStandardMaterial({ color: 0xcfd6dd }));
floor.rotation.x = -Math.PI / 2;
floor.receiveShadow = true;
scene.add(floor, new THREE.GridHelper(8, 16, 0x9aa5b1, 0xb8c1ca));

const body = createBody({ height: 1.75 });
const solver = await LimbSolver.load();
solver.setBody(body);
const input = new BodyInput();
const result = new BodyResult();
const states = [new LimbState(), new LimbState(), new LimbState(), new LimbState()] as const;
// Pelvis over the feet with the knees slightly bent.
const leg = solver.reach(2).maxDistance;
const pelvisHeight = body.ankleHeight + 0.97 * leg - body.offsets[3 * 1 + 1]!;
input.rootPosition.set([0, pelvisHeight, 0]);

const joints = new THREE.InstancedMesh(new THREE.SphereGeometry(0.025, 16, 12), new THREE.MeshStandardMaterial({ color: 0x2f4f6f }), 22);
joints.castShadow = true;
scene.add(joints);
const bonePositions = new Float32Array(21 * 2 * 3);
const boneGeometry = new THREE.BufferGeometry();
boneGeometry.setAttribute('position', new THREE.BufferAttribute(bonePositions, 3));
scene.add(new THREE.LineSegments(boneGeometry, new THREE.LineBasicMaterial({ color: 0x1b2a38 })));
const targetMeshes = [0, 1].map(() => {
  const m = new THREE.Mesh(new THREE.BoxGeometry(0.05, 0.05, 0.05), new THREE.MeshStandardMaterial({ color: 0xd0603a }));
  scene.add(m);
  return m;
});

const m4 = new THREE.Matrix4();
function setVec(v: Float64Array, x: number, y: number, z: number) {
  v[0] = x;
  v[1] = y;
  v[2] = z;
}
let solveMs = 0;
let hudAt = -1e9;
function frame(t: number) {
  const s = t / 1000;
  // Hands trace circles in front of the body; feet stay under the hips, toes forward.
  setVec(input.limbs[0]!.targetPosition, 0.25 + 0.15 * Math.cos(s * 1.3), 1.25 + 0.25 * Math.sin(s * 1.3), 0.3 + 0.1 * Math.sin(s * 0.7));
  setVec(input.limbs[1]!.targetPosition, -0.3 + 0.1 * Math.sin(s * 0.9), 1.15 + 0.2 * Math.cos(s * 0.9), 0.3);
  for (let l = 0; l < 2; l++) {
    const h = input.limbs[l]!.targetPosition;
    input.limbs[l]!.swivel = 0.5;
    targetMeshes[l]!.position.set(h[0]!, h[1]!, h[2]!);
  }
  for (let l = 2; l < 4; l++) {
    setVec(input.limbs[l]!.targetPosition, l === 2 ? 0.1 : -0.1, body.ankleHeight, 0.02 * Math.sin(s));
    setVec(input.limbs[l]!.aim, 0, -0.4, 1);
    input.limbs[l]!.swivel = 0.1;
  }
  const t0 = performance.now();
  solver.solveBody(input, result, states);
  solveMs = 0.9 * solveMs + 0.1 * (performance.now() - t0);
  const p = result.worldPositions;
  for (let j = 0; j < 22; j++) {
    m4.makeTranslation(p[3 * j]!, p[3 * j + 1]!, p[3 * j + 2]!);
    joints.setMatrixAt(j, m4);
  }
  joints.instanceMatrix.needsUpdate = true;
  for (let j = 1, k = 0; j < 22; j++, k += 6) {
    const q = PARENTS[j]!;
    for (let a = 0; a < 3; a++) {
      bonePositions[k + a] = p[3 * q + a]!;
      bonePositions[k + 3 + a] = p[3 * j + a]!;
    }
  }
  boneGeometry.attributes.position!.needsUpdate = true;
  const e = LIMB_JOINTS[0]![2];
  const h = input.limbs[0]!.targetPosition;
  const err = Math.hypot(p[3 * e]! - h[0]!, p[3 * e + 1]! - h[1]!, p[3 * e + 2]! - h[2]!);
  if (t - hudAt < 250) return renderer.render(scene, camera);
  hudAt = t;
  hud.textContent = `manikin-web - limb solver\nsolve (4 limbs) ${(solveMs * 1000).toFixed(1)} us\nleft hand error ${(err * 1000).toFixed(4)} mm\nflags ${Array.from(result.flags).join(' ')}`;
  renderer.render(scene, camera);
}
renderer.setAnimationLoop(frame);
addEventListener('resize', () => {
  camera.aspect = innerWidth / innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(innerWidth, innerHeight);
});
(globalThis as { __manikinDemo?: unknown }).__manikinDemo = { result };
