/**
 * The TypeScript track reader against the shared fixtures in tests/fixtures/tracks/, which the
 * Python tests (training/tests/test_track_format.py) apply too, so both readers accept and
 * reject the same tracks and name the same place.
 */
import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { JOINT_NAMES } from '../src/body/skeleton.js';
import {
  TRACK_SCHEMA,
  TrackFormatError,
  parseTrack,
  stringifyTrack,
  trackerArrays,
  validateTrack,
} from '../src/tracks/index.js';
import type { Track } from '../src/tracks/index.js';

interface Case {
  name: string;
  base?: string;
  remove?: string[];
  patch: Record<string, unknown>;
  expectPath: string | null;
  expectMessage: string | null;
}

function fixtureText(name: string): string {
  return readFileSync(new URL(`./fixtures/tracks/${name}`, import.meta.url), 'utf8');
}
function fixture(name: string): unknown {
  return JSON.parse(fixtureText(name));
}
const CASES = fixture('malformed-cases.json') as Case[];

type Container = Record<string, unknown> | unknown[];

/** (parent container, last key) of a JSON pointer; "-" kept as is. */
function walk(doc: unknown, pointer: string): [Container, string] {
  const segments = pointer.split('/').slice(1).map((s) => s.replace(/~1/g, '/').replace(/~0/g, '~'));
  let parent = doc as Container;
  for (const s of segments.slice(0, -1)) parent = (parent as Record<string, unknown>)[s] as Container;
  return [parent, segments[segments.length - 1]!];
}

/** The case's base fixture with `remove` (in order) and then `patch` applied. */
function applyCase(c: Pick<Case, 'base' | 'remove' | 'patch'>): unknown {
  let doc = fixture(c.base ?? 'valid-minimal.json');
  for (const pointer of c.remove ?? []) {
    const [parent, key] = walk(doc, pointer);
    if (Array.isArray(parent)) parent.splice(Number(key), 1);
    else delete parent[key];
  }
  for (const [pointer, value] of Object.entries(c.patch)) {
    const copy = structuredClone(value);
    if (pointer === '') {
      doc = copy;
      continue;
    }
    const [parent, key] = walk(doc, pointer);
    if (Array.isArray(parent)) {
      if (key === '-') parent.push(copy);
      else parent[Number(key)] = copy;
    } else {
      parent[key] = copy;
    }
  }
  return doc;
}

function failure(f: () => unknown): TrackFormatError {
  try {
    f();
  } catch (e) {
    if (e instanceof TrackFormatError) return e;
    throw e;
  }
  throw new Error('expected a TrackFormatError');
}

describe('track format: schema', () => {
  it('is draft 2020-12, versioned, and lists the body model joints', () => {
    const s = TRACK_SCHEMA as {
      $schema: string;
      properties: { format: { const: string }; version: { const: number } };
      $defs: { jointNames: { prefixItems: { const: string }[] } };
    };
    expect(s.$schema).toBe('https://json-schema.org/draft/2020-12/schema');
    expect(s.properties.format.const).toBe('manikin-track');
    expect(s.properties.version.const).toBe(1);
    expect(s.$defs.jointNames.prefixItems.map((p) => p.const)).toEqual([...JOINT_NAMES]);
  });

  it('is the file in schemas/', () => {
    const file = JSON.parse(readFileSync(new URL('../schemas/track.schema.json', import.meta.url), 'utf8'));
    expect(TRACK_SCHEMA).toEqual(file);
  });
});

describe('track format: valid fixtures', () => {
  for (const name of ['valid-minimal.json', 'valid-full.json']) {
    it(`reads ${name}`, () => {
      const track = parseTrack(fixtureText(name));
      expect(track.frames).toBe(5);
      expect(track.format).toBe('manikin-track');
    });
  }
});

describe('track format: shared cases (tests/fixtures/tracks/malformed-cases.json)', () => {
  it('has unique case names', () => {
    expect(new Set(CASES.map((c) => c.name)).size).toBe(CASES.length);
  });
  for (const c of CASES) {
    it(c.name, () => {
      const doc = applyCase(c);
      if (c.expectPath === null) {
        expect(() => validateTrack(doc)).not.toThrow();
        return;
      }
      const e = failure(() => validateTrack(doc));
      expect(e.path, e.message).toBe(c.expectPath);
      expect(e.reason).toContain(c.expectMessage);
      expect(e.message).toBe(`${e.path || '(root)'}: ${e.reason}`);
      expect(String(e)).toBe(`TrackFormatError: ${e.message}`);
    });
  }
});

describe('track format: beyond the shared cases', () => {
  it.each([
    ['/head/positions/4', NaN, '/head/positions/4'],
    ['/times/1', Infinity, '/times/1'],
    ['/body/height', NaN, '/body/height'],
    ['/floorHeight', -Infinity, '/floorHeight'],
  ])('refuses a non-finite number in memory at %s', (pointer, value, path) => {
    const doc = applyCase({ patch: {} });
    const [parent, key] = walk(doc, pointer);
    (parent as Record<string, unknown>)[key] = value;
    const e = failure(() => validateTrack(doc));
    expect(e.path).toBe(path);
    expect(e.reason).toContain('must be a finite number, got ');
  });

  it('refuses a non-finite number in a long array with the same words as Python', () => {
    const doc = fixture('valid-full.json') as Track;
    doc.groundTruth!.positions[100] = NaN;
    expect(failure(() => validateTrack(doc)).message).toBe('/groundTruth/positions/100: must be a finite number, got NaN');
  });

  it('reads a number too large for a double as Infinity and refuses it', () => {
    const text = JSON.stringify(fixture('valid-minimal.json')).replace('"floorHeight":0', '"floorHeight":1e999');
    expect(failure(() => parseTrack(text)).message).toBe('/floorHeight: must be a finite number, got Infinity');
  });

  it('reports a JSON syntax error with its position (the same as Python)', () => {
    const e = failure(() => parseTrack('{\n  "format": "manikin-track",\n  "version": 1,,\n}\n'));
    expect(e.path).toBe('');
    expect(e.reason).toMatch(/^not valid JSON at line 3, column 16 \(offset 46\): /);
    expect(String(e)).toMatch(/^TrackFormatError: \(root\): not valid JSON at line 3/);
  });

  it.each([
    ['NaN literal', fixtureText('valid-minimal.json').replace('1.62, 0.005', 'NaN, 0.005'), 10, 13],
    ['truncated', '{"format": "manikin-track", "times": [0, 1', 1, 43],
    ['single quotes', "{'format': 1}", 1, 2],
    ['trailing text', '{} x', 1, 4],
    ['bad escape', '{"a": "\\q"}', 1, 8],
  ])('locates a syntax error: %s', (_name, text, line, column) => {
    const e = failure(() => parseTrack(text));
    expect(e.path).toBe('');
    expect(e.reason).toContain(`not valid JSON at line ${line}, column ${column} `);
  });

  it('writes compact JSON that reads back equal', () => {
    const track = parseTrack(fixtureText('valid-full.json'));
    const text = stringifyTrack(track);
    expect(text).not.toContain('\n');
    expect(text).not.toContain(': ');
    expect(parseTrack(text)).toEqual(track);
  });

  it('refuses to write an invalid track', () => {
    const track = parseTrack(fixtureText('valid-minimal.json'));
    track.times[2] = track.times[1]!;
    expect(failure(() => stringifyTrack(track)).path).toBe('/times/2');
  });

  it('rounds when asked and validates the rounded track', () => {
    const track = parseTrack(fixtureText('valid-minimal.json'));
    track.head.positions[0] = 0.1234567891;
    expect(stringifyTrack(track, { decimals: 6 })).toContain('"positions":[0.123457,');
    expect(failure(() => stringifyTrack(track, { decimals: 1 })).path).toMatch(/^\/times\//);
  });

  it('gives a tracker as Float32Arrays', () => {
    const track = parseTrack(fixtureText('valid-full.json'));
    const head = trackerArrays(track.head);
    expect(head.positions).toBeInstanceOf(Float32Array);
    expect(head.positions.length).toBe(3 * track.frames);
    expect(head.rotations!.length).toBe(4 * track.frames);
    expect(trackerArrays(track.feet!.left).rotations).toBeNull();
    expect(trackerArrays(track.left).valid).toEqual([true, true, false, true, true]);
  });

  it('validates a long track quickly', () => {
    const frames = 1800;
    const track = parseTrack(fixtureText('valid-minimal.json'));
    const q = [0, 0, 0, 1];
    const big: Track = {
      ...track,
      frames,
      times: Array.from({ length: frames }, (_, i) => i / 60),
      head: { device: 'headset', positions: new Array<number>(3 * frames).fill(0.5), rotations: Array.from({ length: frames }, () => q).flat() },
      left: { device: 'hand', positions: new Array<number>(3 * frames).fill(0.5), rotations: Array.from({ length: frames }, () => q).flat() },
      right: { device: 'hand', positions: new Array<number>(3 * frames).fill(0.5), rotations: Array.from({ length: frames }, () => q).flat() },
      groundTruth: {
        jointNames: [...JOINT_NAMES],
        positions: new Array<number>(66 * frames).fill(0.1),
        localRotations: Array.from({ length: 22 * frames }, () => q).flat(),
      },
    };
    const t0 = performance.now();
    validateTrack(big);
    expect(performance.now() - t0).toBeLessThan(2000);
  });
});

describe('the schema validator', () => {
  it('is generated ahead of time from the schema (no code compiled at run time) and is current', async () => {
    const { execFileSync } = await import('node:child_process');
    const { readFileSync: read } = await import('node:fs');
    execFileSync(process.execPath, [new URL('../scripts/build-validators.mjs', import.meta.url).pathname, '--check']);
    const src = read(new URL('../src/tracks/track-format.ts', import.meta.url), 'utf8');
    expect(src).not.toMatch(/new Ajv|\.compile\(/);
  });
});

describe('track format: nesting', () => {
  it('refuses a document nested 100,000 deep with a TrackFormatError, not a stack overflow', async () => {
    const { parseTrack, TrackFormatError } = await import('../src/tracks/track-format.js');
    const text = '{"format": "manikin-track", "version": 1, "labels": ' + '['.repeat(100_000) + ']'.repeat(100_000) + '}';
    let caught: unknown;
    try {
      parseTrack(text);
    } catch (e) {
      caught = e;
    }
    expect(caught).toBeInstanceOf(TrackFormatError);
    expect((caught as Error).message).toMatch(/nested (deeper than 32 levels|too deeply to read)/);
  });
});
