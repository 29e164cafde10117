/**
 * Two pipelines in one process (two avatars, or the demo's live model beside its offline one):
 * their network steps overlap. onnxruntime-web's wasm module takes one run at a time, and two in
 * flight used to hang the process (runInTurn in network-model.ts). Run in a child process, so a
 * hang is a failed test, not a stuck test runner.
 */
import { spawnSync } from 'node:child_process';
import { fileURLToPath } from 'node:url';
import { expect, it } from 'vitest';

it('two pipelines with overlapping network steps both run to the end', () => {
  const script = fileURLToPath(new URL('./child/two-pipelines.ts', import.meta.url));
  const r = spawnSync(process.execPath, ['--import', 'tsx', script], { encoding: 'utf8', timeout: 45_000 });
  expect(r.signal, `the child hung (killed by ${r.signal}); stderr: ${r.stderr}`).toBeNull();
  expect(r.status, r.stderr).toBe(0);
  const out = JSON.parse(r.stdout.trim().split('\n').pop()!) as { accepted: number; threeValid: boolean; fiveValid: boolean };
  expect(out).toEqual({ accepted: 120, threeValid: true, fiveValid: true });
});
