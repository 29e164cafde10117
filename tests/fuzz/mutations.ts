/**
 * Generated inputs for fuzzing (fast-check arbitraries): real files, mutated. Random bytes
 * rarely get past a parser's first check, so every input starts from a valid track, BVH or
 * frame stream and changes a few things in it: lines deleted, repeated or cut, tokens replaced
 * by extreme or malformed numbers and keywords, JSON values replaced, removed or nested deep.
 * The Python side (training/tests/test_fuzz.py) mutates the same way with Hypothesis.
 */
import fc from 'fast-check';

/** Numbers as text that readers get wrong: extremes, non-numbers, almost-numbers. */
const NUMBER_TEXTS = ['0', '-0', '1', '-1', '1e300', '-1e300', '1e-300', '1e308', '1e309', 'NaN', 'nan', 'Infinity', '-inf', '1e9', '-1e9', '123456789012345678901234567890', '0x10', '1,5', '', '.', '-', 'e5', '1e', '+1', '00'];
/** BVH words, brackets and whitespace oddities. */
const BVH_WORDS = ['HIERARCHY', 'ROOT', 'JOINT', 'End', 'Site', 'End Site', '{', '}', 'OFFSET', 'CHANNELS', 'MOTION', 'Frames:', 'Frame', 'Time:', 'Frame Time:', 'Xposition', 'Yposition', 'Zposition', 'Xrotation', 'Yrotation', 'Zrotation', '3', '6', '\t', '\r', '\u0000', '\ufeff', 'é'];

export const numberText: fc.Arbitrary<string> = fc.oneof(fc.constantFrom(...NUMBER_TEXTS), fc.double().map(String), fc.integer().map(String));
/** Well-formed numbers, extremes included: a file that stays valid but says something absurd. */
export const validNumberText: fc.Arbitrary<string> = fc.oneof(fc.double({ noNaN: true, noDefaultInfinity: true }).map(String), fc.constantFrom('0', '-0', '1e300', '-1e300', '1e-300', '360', '-720', '1e6', '90.5'));
const token: fc.Arbitrary<string> = fc.oneof(numberText, fc.constantFrom(...BVH_WORDS), fc.string({ maxLength: 12 }));

/** An edit of a text's lines. `line` and `index` are fractions of the line count, word count. */
export type LineEdit =
  | { kind: 'delete'; line: number; count: number }
  | { kind: 'repeat'; line: number; count: number; times: number }
  | { kind: 'token'; line: number; index: number; text: string }
  | { kind: 'number'; line: number; index: number; text: string }
  | { kind: 'insert'; line: number; text: string }
  | { kind: 'truncate'; at: number };

// (Unbiased: fast-check leans towards small values, which would hit the first line most.)
const fraction = fc.noBias(fc.integer({ min: 0, max: 2 ** 30 - 1 })).map((x) => x / 2 ** 30);

export const lineEdit: fc.Arbitrary<LineEdit> = fc.oneof(
  fc.record({ kind: fc.constant('delete' as const), line: fraction, count: fc.integer({ min: 1, max: 5 }) }),
  fc.record({ kind: fc.constant('repeat' as const), line: fraction, count: fc.integer({ min: 1, max: 6 }), times: fc.integer({ min: 1, max: 300 }) }),
  { arbitrary: fc.record({ kind: fc.constant('token' as const), line: fraction, index: fraction, text: token }), weight: 3 },
  { arbitrary: fc.record({ kind: fc.constant('token' as const), line: fraction, index: fraction, text: validNumberText }), weight: 3 },
  fc.record({ kind: fc.constant('insert' as const), line: fraction, text: fc.array(token, { maxLength: 8 }).map((t) => t.join(' ')) }),
  fc.record({ kind: fc.constant('truncate' as const), at: fraction }),
);

/** Apply line edits to a text (the first lines are hit as often as any: headers matter). */
export function editLines(text: string, edits: readonly LineEdit[]): string {
  let lines = text.split('\n');
  for (const e of edits) {
    const n = Math.max(1, lines.length);
    if (e.kind === 'truncate') {
      const joined = lines.join('\n');
      lines = joined.slice(0, Math.floor(e.at * joined.length)).split('\n');
      continue;
    }
    const i = Math.floor(e.line * n);
    if (e.kind === 'delete') lines.splice(i, e.count);
    else if (e.kind === 'repeat') {
      const block = lines.slice(i, i + e.count);
      lines.splice(i, 0, ...Array.from({ length: e.times }, () => block).flat());
    } else if (e.kind === 'insert') lines.splice(i, 0, e.text);
    else if (e.kind === 'number') {
      // The index-th word of the line that is a number (none: the line stays).
      const words = (lines[i] ?? '').split(/(\s+)/);
      const at = words.flatMap((w, k) => (w && !Number.isNaN(Number(w)) && /\d/.test(w) ? [k] : []));
      if (at.length) words[at[Math.floor(e.index * at.length)]!] = e.text;
      lines[i] = words.join('');
    } else {
      const words = (lines[i] ?? '').split(/(\s+)/);
      const w = Math.floor(e.index * Math.ceil(words.length / 2)) * 2;
      words[w] = e.text;
      lines[i] = words.join('');
    }
  }
  return lines.join('\n');
}

/** A well-formed number put in place of a word: the file stays well formed, its values absurd. */
export const numberEdit: fc.Arbitrary<LineEdit> = fc.record({ kind: fc.constant('number' as const), line: fraction, index: fraction, text: validNumberText });

/** A text with line edits applied (half of them: numbers changed only). */
export function editedText(seeds: readonly string[]): fc.Arbitrary<string> {
  const edits = fc.oneof(fc.array(lineEdit, { minLength: 1, maxLength: 6 }), fc.array(numberEdit, { minLength: 1, maxLength: 12 }));
  return fc.tuple(fc.constantFrom(...seeds), edits).map(([seed, e]) => editLines(seed, e));
}

/** JSON values a mutation puts in: any JSON, extreme numbers, wrong shapes. */
const jsonValue: fc.Arbitrary<unknown> = fc.oneof(
  fc.jsonValue({ maxDepth: 2 }),
  fc.constantFrom(1e300, -1e300, 1e308, -0, 0, 1e9 + 1, -1e9 - 1, 2.5, 1e6, 0.1, 3, 4),
  fc.double(),
  fc.constantFrom('', 'x', 'manikin-track', 'headset', 'controller', 'hand', 'mocap-wrist', null, true, [], {}),
);

/** An edit of a parsed JSON document at the `path`-th node (in walk order, modulo the count). */
export type JsonEdit =
  | { kind: 'replace'; path: number; value: unknown }
  | { kind: 'delete'; path: number }
  | { kind: 'grow'; path: number; times: number }
  | { kind: 'shrink'; path: number; keep: number }
  | { kind: 'scale'; path: number; factor: number }
  | { kind: 'nest'; path: number; depth: number };

export const jsonEdit: fc.Arbitrary<JsonEdit> = fc.oneof(
  { arbitrary: fc.record({ kind: fc.constant('replace' as const), path: fc.nat(), value: jsonValue }), weight: 4 },
  fc.record({ kind: fc.constant('delete' as const), path: fc.nat() }),
  fc.record({ kind: fc.constant('grow' as const), path: fc.nat(), times: fc.integer({ min: 1, max: 50 }) }),
  fc.record({ kind: fc.constant('shrink' as const), path: fc.nat(), keep: fc.nat({ max: 5 }) }),
  fc.record({ kind: fc.constant('scale' as const), path: fc.nat(), factor: fc.constantFrom(-1, 0, 1e-9, 1e3, 1e9, 1e300) }),
  fc.record({ kind: fc.constant('nest' as const), path: fc.nat(), depth: fc.integer({ min: 2, max: 100_000 }) }),
);

type Json = unknown;
type Holder = { parent: Record<string, Json> | Json[]; key: string | number };

/** Every node of a document (long arrays: their first three entries and the last). */
function holders(root: Record<string, Json>): Holder[] {
  const out: Holder[] = [];
  const walk = (v: Json) => {
    if (Array.isArray(v)) {
      const idx = v.length > 4 ? [0, 1, 2, v.length - 1] : v.map((_, i) => i);
      for (const i of idx) {
        out.push({ parent: v, key: i });
        walk(v[i]);
      }
    } else if (v && typeof v === 'object') {
      for (const k of Object.keys(v)) {
        out.push({ parent: v as Record<string, Json>, key: k });
        walk((v as Record<string, Json>)[k]);
      }
    }
  };
  walk(root);
  return out;
}

/** Nesting this deep is written as text: JSON.stringify would recurse. */
const NEST_MARK = '\u0001nest:';

function scaled(v: Json, f: number): Json {
  if (typeof v === 'number') return v * f;
  if (Array.isArray(v)) return v.map((x) => scaled(x, f));
  return v;
}

/** Apply JSON edits to a copy of `seed` and write it as text. */
export function editJson(seed: Record<string, Json>, edits: readonly JsonEdit[]): string {
  const doc = structuredClone(seed);
  for (const e of edits) {
    const hs = holders(doc);
    if (!hs.length) break;
    const { parent, key } = hs[e.path % hs.length]!;
    const get = () => (parent as Record<string | number, Json>)[key];
    const set = (v: Json) => ((parent as Record<string | number, Json>)[key] = v);
    if (e.kind === 'replace') set(structuredClone(e.value));
    else if (e.kind === 'delete') {
      if (Array.isArray(parent)) parent.splice(key as number, 1);
      else delete parent[key as string];
    } else if (e.kind === 'grow') {
      // (At most 20,000 entries: a bigger document is slower to read, not a different case.)
      const v = get();
      if (Array.isArray(v)) {
        if (v.length * e.times <= 20_000) set(Array.from({ length: e.times }, () => v).flat());
      } else if (Array.isArray(parent)) parent.splice(key as number, 0, ...Array.from({ length: e.times }, () => v));
    } else if (e.kind === 'shrink') {
      const v = get();
      if (Array.isArray(v)) set(v.slice(0, e.keep));
    } else if (e.kind === 'scale') set(scaled(get(), e.factor));
    else set(`${NEST_MARK}${e.depth}`);
  }
  return JSON.stringify(doc).replace(/"\\u0001nest:(\d+)"/g, (_, d: string) => '['.repeat(Number(d)) + ']'.repeat(Number(d)));
}

/** A document with JSON edits applied, written as text (sometimes also cut or with lines edited). */
export function editedJson(seeds: readonly Record<string, unknown>[]): fc.Arbitrary<string> {
  return fc
    .tuple(fc.constantFrom(...seeds), fc.array(jsonEdit, { minLength: 1, maxLength: 4 }), fc.option(fc.array(lineEdit, { maxLength: 2 }), { freq: 8 }))
    .map(([seed, edits, lines]) => {
      const text = editJson(seed, edits);
      return lines ? editLines(text.replace(/,/g, ',\n'), lines) : text;
    });
}

/** A value a mutated tracker frame field takes: wrong numbers, wrong types, missing. */
export const frameValue: fc.Arbitrary<unknown> = fc.oneof(
  fc.constantFrom(Number.NaN, Infinity, -Infinity, 1e300, -1e300, 1e9, 1e4 + 1, 0, -0, 2, 1e-12),
  fc.constantFrom(null, undefined, 'x', '1', true, {}, [], [1], [0, 0, 0, 0], [Number.NaN, 0, 0], new Float64Array(2), new Float32Array([0, 1.6, 0, 0, 0, 0, 1])),
  fc.double(),
);

/** Where in a three-point frame a mutation lands. */
export const FRAME_FIELDS = ['time', 'head', 'left', 'right', 'head.position', 'head.orientation', 'left.position', 'left.orientation', 'right.position', 'right.orientation', 'head.position.0', 'head.position.1', 'head.orientation.3', 'left.position.2', 'right.orientation.0', 'left.device', 'right.device', 'head.device', 'left.profile', 'feet'] as const;

export interface FrameEdit {
  frame: number;
  field: (typeof FRAME_FIELDS)[number];
  value: unknown;
}

export const frameEdit: fc.Arbitrary<FrameEdit> = fc.record({ frame: fc.nat(), field: fc.constantFrom(...FRAME_FIELDS), value: frameValue });

/** Set `field` (a dotted path) of a frame copy to `value`, copying what it changes. */
export function editFrame<T extends object>(frame: T, field: string, value: unknown): T {
  const parts = field.split('.');
  const out: Record<string, unknown> = { ...(frame as Record<string, unknown>) };
  let node: Record<string, unknown> = out;
  for (let i = 0; i < parts.length - 1; i++) {
    const k = parts[i]!;
    const child = node[k];
    if (child === null || typeof child !== 'object') {
      node[k] = value;
      return out as T;
    }
    node[k] = ArrayBuffer.isView(child) ? Array.from(child as unknown as ArrayLike<number>) : Array.isArray(child) ? [...child] : { ...(child as object) };
    node = node[k] as Record<string, unknown>;
  }
  node[parts[parts.length - 1]!] = value;
  return out as T;
}
