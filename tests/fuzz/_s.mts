import { manikinProgram } from '../../src/cli/program.js';
import { mkdtempSync } from 'node:fs';
const d = mkdtempSync('/tmp/mf-');
for (const model of ['manikin-l', 'manikin-s', 'manikin-5p']) for (let k = 0; k < 3; k++) {
  const t0 = performance.now();
  try { await manikinProgram({ print: () => {}, progress: () => {}, commanderOutput: () => {} }).parseAsync(['solve', 'tests/fixtures/tracks/valid-full.json', '--out', `${d}/o.json`, '--model', model], { from: 'user' }); } catch (e) { console.log(String(e).slice(0, 200)); }
  console.log(model, (performance.now() - t0).toFixed(0), 'ms');
}
process.exit(0);
