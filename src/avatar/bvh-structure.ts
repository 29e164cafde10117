/**
 * A BVH file's structure checked before three's BVHLoader reads it. The loader logs what it does
 * not understand (a missing `{` or OFFSET, an unknown channel name) and goes on, which gives a
 * wrong skeleton or shifts a frame's values onto the wrong channels; it also ignores extra
 * values and extra frame lines. This walks the same lines (as the loader splits them) and fails
 * on the first thing that is not BVH, with its line number. It reads the hierarchy without
 * recursion, so a hierarchy of any depth fails cleanly past MAX_BVH_DEPTH.
 */

export const BVH_CHANNELS: ReadonlySet<string> = new Set(['Xposition', 'Yposition', 'Zposition', 'Xrotation', 'Yrotation', 'Zrotation']);
/** Deepest joint nesting accepted (as the Python reader: no body has more than a few dozen). */
export const MAX_BVH_DEPTH = 256;

export interface BvhStructure {
  frames: number;
  frameTime: number;
  /** Channels of a frame line, all joints together. */
  channels: number;
  /**
   * Per joint (ROOT and JOINTs in file order, End Sites left out: three's BVHLoader's bone order
   * without its ENDSITE bones), which of x, y, z it has a position channel for.
   */
  positionChannels: [boolean, boolean, boolean][];
  /**
   * Every node in file order (pre-order, as three's BVHLoader lists its bones, End Sites included):
   * a joint's whole name (BVHLoader keeps only its first word: `Bip01 L Thigh` would be `Bip01`),
   * or null for an End Site.
   */
  nodes: (string | null)[];
}

const NUMBER = /^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$/;

/** Check `text`; returns its frame count, frame time and channels, or throws `fail(message)`. */
export function checkBvhStructure(text: string, fail: (message: string) => Error): BvhStructure {
  const rows = text.split('\n');
  let k = 0;
  /** The next non-blank line's words and its 1-based number (null at the end). */
  const next = (): { words: string[]; line: number } | null => {
    while (k < rows.length) {
      const s = rows[k++]!.trim();
      if (s) return { words: s.split(/\s+/), line: k };
    }
    return null;
  };
  const expect = (what: string): { words: string[]; line: number } => {
    const r = next();
    if (!r) throw fail(`the file ends where ${what} should be`);
    return r;
  };
  const at = (line: number, message: string) => fail(`line ${line}: ${message}`);
  const numbers = (words: string[], line: number, what: string) => {
    for (const w of words) if (!NUMBER.test(w) || !Number.isFinite(Number(w))) throw at(line, `${what}: "${w}" is not a number`);
  };

  const first = expect('HIERARCHY');
  if (first.words.join(' ') !== 'HIERARCHY') throw at(first.line, 'not a BVH file (it must start with HIERARCHY)');
  const root = expect('ROOT');
  if (root.words[0] !== 'ROOT' || root.words.length < 2) throw at(root.line, `expected "ROOT <name>", got "${root.words.join(' ')}"`);

  let channels = 0;
  const positionChannels: [boolean, boolean, boolean][] = [];
  const nodes: (string | null)[] = [];
  let depth = 0;
  const open = (kind: 'joint' | 'end', name: string) => {
    if (++depth > MAX_BVH_DEPTH) throw fail(`joints nested deeper than ${MAX_BVH_DEPTH}`);
    const brace = expect(`"{" after ${name}`);
    if (brace.words.join(' ') !== '{') throw at(brace.line, `expected "{" after ${name}, got "${brace.words.join(' ')}"`);
    const offset = expect(`the OFFSET of ${name}`);
    if (offset.words[0] !== 'OFFSET' || offset.words.length !== 4) throw at(offset.line, `expected "OFFSET x y z" in ${name}, got "${offset.words.join(' ')}"`);
    numbers(offset.words.slice(1), offset.line, `OFFSET of ${name}`);
    nodes.push(kind === 'end' ? null : name.slice(name.indexOf(' ') + 1));
    if (kind === 'end') {
      const close = expect(`"}" closing the End Site of ${name}`);
      if (close.words.join(' ') !== '}') throw at(close.line, `an End Site has only its OFFSET, then "}"; got "${close.words.join(' ')}"`);
      depth--;
      return;
    }
    const c = expect(`the CHANNELS of ${name}`);
    const count = Number(c.words[1]);
    if (c.words[0] !== 'CHANNELS' || !Number.isInteger(count) || count < 0 || count > 6) throw at(c.line, `expected "CHANNELS <0..6> <names>" in ${name}, got "${c.words.join(' ')}"`);
    const names = c.words.slice(2);
    const bad = names.find((n) => !BVH_CHANNELS.has(n));
    if (bad !== undefined) throw at(c.line, `unknown channel "${bad}" in ${name} (channels are ${[...BVH_CHANNELS].join(', ')})`);
    if (names.length !== count) throw at(c.line, `"CHANNELS ${count}" in ${name} lists ${names.length} channel${names.length === 1 ? '' : 's'}`);
    channels += count;
    positionChannels.push([names.includes('Xposition'), names.includes('Yposition'), names.includes('Zposition')]);
  };

  open('joint', `ROOT ${root.words.slice(1).join(' ')}`);
  let parent = `ROOT ${root.words.slice(1).join(' ')}`;
  while (depth > 0) {
    const r = expect(`"}" (${depth} joint${depth === 1 ? '' : 's'} still open)`);
    const w = r.words;
    if (w[0] === 'JOINT' && w.length >= 2) {
      parent = `JOINT ${w.slice(1).join(' ')}`;
      open('joint', parent);
    } else if (w[0] === 'End' && w[1] === 'Site' && w.length === 2) open('end', parent);
    else if (w.length === 1 && w[0] === '}') depth--;
    else throw at(r.line, `expected JOINT <name>, End Site or "}", got "${w.join(' ')}"`);
  }

  const motion = expect('MOTION');
  if (motion.words.join(' ') !== 'MOTION') throw at(motion.line, `expected MOTION after the hierarchy, got "${motion.words.join(' ')}"`);
  const f = expect('"Frames: <count>"');
  const frames = Number(f.words[1]);
  if (f.words[0] !== 'Frames:' || f.words.length !== 2 || !Number.isInteger(frames) || frames < 2) throw at(f.line, `expected "Frames: <count>" with a whole number of at least 2, got "${f.words.join(' ')}"`);
  const t = expect('"Frame Time: <seconds>"');
  const frameTime = Number(t.words[2]);
  if (t.words[0] !== 'Frame' || t.words[1] !== 'Time:' || t.words.length !== 3 || !(frameTime > 0 && frameTime < 10)) throw at(t.line, `expected "Frame Time: <seconds>" with a positive number of seconds, got "${t.words.join(' ')}"`);
  for (let i = 0; i < frames; i++) {
    const r = next();
    if (!r) throw fail(`"Frames: ${frames}" but the file has ${i} frame line${i === 1 ? '' : 's'}`);
    if (r.words.length !== channels) throw at(r.line, `a frame line has ${r.words.length} values, expected ${channels} (the channels declared in the hierarchy)`);
    numbers(r.words, r.line, `frame ${i}`);
  }
  const extra = next();
  if (extra) throw at(extra.line, `more frame lines than "Frames: ${frames}" (or text after the motion)`);
  return { frames, frameTime, channels, positionChannels, nodes };
}
