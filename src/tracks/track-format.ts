/**
 * The track format: the one file format for "what the trackers saw" (docs/track-format.md),
 * shared by the recorder, the player, the CLI and the evaluation.
 *
 * A track is a JSON object described by `schemas/track.schema.json`. The Python reader
 * (`training/manikin_train/track_format.py`) applies the same checks in the same order and words
 * its errors the same way; the shared cases in `tests/fixtures/tracks/` keep the two in step.
 *
 * Validation stops at the first problem: (1) an object with `"format": "manikin-track"` and a
 * version this reader knows; (2) every number finite; (3) the JSON Schema (ajv; of several
 * violations the first in path order is reported; the validator is generated ahead of time,
 * scripts/build-validators.mjs, so nothing is compiled at run time); (4) what a schema cannot say: array lengths
 * against `frames`, strictly increasing times, unit quaternions, a relative `source.file`,
 * `source.frameRange` start before end, an attribution for CC BY licences.
 */
import type { ErrorObject } from 'ajv/dist/2020.js';
import { validate as schemaValidate } from './track-schema-validator.js';
import schema from '../../schemas/track.schema.json' with { type: 'json' };
import { JOINT_COUNT, JOINT_NAMES } from '../body/skeleton.js';
import type { JointName } from '../body/skeleton.js';
import { MAX_TIME } from '../runtime/tracker-input.js';

/** Value of the track's `format` field. */
export const TRACK_FORMAT = 'manikin-track';
/** The format version this module reads and writes. */
export const TRACK_VERSION = 1;
/** Allowed deviation of a quaternion's length from 1. */
export const QUATERNION_TOLERANCE = 1e-3;
/** The JSON Schema of the track format (schemas/track.schema.json). */
export const TRACK_SCHEMA: unknown = schema;

export const HEAD_DEVICES = ['headset', 'mocap-head'] as const;
export const HAND_DEVICES = ['controller', 'hand', 'mocap-wrist'] as const;
/** `headset`: the WebXR viewer pose; `mocap-head`: the SMPL head joint of motion capture. */
export type HeadDevice = (typeof HEAD_DEVICES)[number];
/** `controller`: the grip space; `hand`: the XRHand wrist joint; `mocap-wrist`: the SMPL wrist joint. */
export type HandDevice = (typeof HAND_DEVICES)[number];

/** One tracker over time. Flat, frame-major arrays: 3 numbers per frame, 4 per quaternion. */
export interface TrackerTrack<D extends string = HeadDevice | HandDevice> {
  device: D;
  /** WebXR input profile id, e.g. "meta-quest-touch-plus". */
  profile?: string;
  /** frames x (x, y, z), metres, WebXR frame (right-handed, y up). */
  positions: number[];
  /** frames x (x, y, z, w) unit quaternions: orientation, tracker to world. */
  rotations: number[];
  /** false where tracking was lost (the pose there is a placeholder). */
  valid?: boolean[];
}

/** A joint followed over time (the feet's ankles, the pelvis). */
export interface PointTrack {
  positions: number[];
  rotations?: number[];
  valid?: boolean[];
}

export interface GroundTruth {
  /** Always the 22 SMPL names in SMPL order (JOINT_NAMES). */
  jointNames: JointName[];
  /** frames x 22 x (x, y, z) global joint positions, metres. */
  positions: number[];
  /** frames x 22 x (x, y, z, w): rotation relative to the parent and the T-pose (the root's is global). */
  localRotations: number[];
  /** Per frame, whether each foot touches the floor. */
  contacts?: { left: boolean[]; right: boolean[] };
}

export interface BoneLengths {
  upperArm: number;
  forearm: number;
  thigh: number;
  shank: number;
  torso: number;
}

export interface TrackBody {
  /** Standing height, sole to the top of the head, metres. */
  height: number;
  boneLengths: BoneLengths;
  /** 22 x 3 rest offsets, joint-major, metres (Body.offsets). */
  offsets?: number[];
  ankleHeight?: number;
  headTop?: number;
}

export interface TrackSource {
  name: string;
  /** Relative to the data set's root. */
  file?: string;
  /** [start, end) source frames, end exclusive. */
  frameRange?: [number, number];
}

export interface TrackLicence {
  /** SPDX id, e.g. "CC-BY-NC-4.0". */
  id: string;
  attribution: string;
}

export interface TrackLabels {
  content?: string;
  style?: string;
  [label: string]: string | undefined;
}

export interface Track {
  $schema?: string;
  format: typeof TRACK_FORMAT;
  version: typeof TRACK_VERSION;
  frames: number;
  /** Nominal frame rate; `times` is authoritative. */
  fps?: number;
  /** Seconds, strictly increasing. */
  times: number[];
  head: TrackerTrack<HeadDevice>;
  left: TrackerTrack<HandDevice>;
  right: TrackerTrack<HandDevice>;
  feet?: { left: PointTrack; right: PointTrack };
  pelvis?: PointTrack;
  groundTruth?: GroundTruth;
  body: TrackBody;
  /** y of the floor, metres. */
  floorHeight: number;
  source: TrackSource;
  licence: TrackLicence;
  labels?: TrackLabels;
}

/**
 * A value is not a valid track. `path` is a JSON pointer into it (`/head/rotations/68`; "" for
 * the whole document), `reason` what is wrong there; `message` is `"<path>: <reason>"`.
 */
export class TrackFormatError extends Error {
  override readonly name = 'TrackFormatError';
  constructor(
    readonly path: string,
    readonly reason: string,
  ) {
    super(`${path || '(root)'}: ${reason}`);
  }
}

// --- wording shared with the Python reader ------------------------------------------------------

type JsonObject = { [key: string]: unknown };

function isObject(v: unknown): v is JsonObject {
  return typeof v === 'object' && v !== null && !Array.isArray(v);
}

function round6(x: number): string {
  return String(Number(x.toPrecision(6)));
}

function describe(value: unknown): string {
  if (value === null) return 'null';
  if (typeof value === 'boolean' || typeof value === 'number') return String(value);
  if (typeof value === 'string') {
    const text = JSON.stringify(value);
    return text.length <= 60 ? text : `${text.slice(0, 56)}..."`;
  }
  if (Array.isArray(value)) return 'an array';
  if (typeof value === 'object') return 'an object';
  return typeof value;
}

const TYPE_NAMES: Record<string, string> = {
  number: 'a number',
  integer: 'an integer',
  string: 'a string',
  boolean: 'a boolean',
  array: 'an array',
  object: 'an object',
  null: 'null',
};

function typeText(expected: string | string[]): string {
  const names = Array.isArray(expected) ? expected : expected.split(',');
  return names.map((n) => TYPE_NAMES[n] ?? n).join(' or ');
}

function escapeSegment(s: string | number): string {
  return String(s).replace(/~/g, '~0').replace(/\//g, '~1');
}

function unescapeSegment(s: string): string {
  return s.replace(/~1/g, '/').replace(/~0/g, '~');
}

type Issue = { path: string; reason: string };

function compareIssues(a: Issue, b: Issue): number {
  const sa = a.path.split('/').slice(1).map(unescapeSegment);
  const sb = b.path.split('/').slice(1).map(unescapeSegment);
  for (let i = 0; i < Math.min(sa.length, sb.length); i++) {
    const x = sa[i]!;
    const y = sb[i]!;
    const xn = /^[0-9]+$/.test(x);
    const yn = /^[0-9]+$/.test(y);
    if (xn && yn) {
      const d = Number(x) - Number(y);
      if (d !== 0) return d;
    } else if (xn !== yn) {
      return xn ? -1 : 1;
    } else if (x !== y) {
      return x < y ? -1 : 1;
    }
  }
  if (sa.length !== sb.length) return sa.length - sb.length;
  return a.reason < b.reason ? -1 : a.reason > b.reason ? 1 : 0;
}

// --- step 1: format and version -----------------------------------------------------------------

function checkHeader(value: unknown): asserts value is JsonObject {
  if (!isObject(value)) throw new TrackFormatError('', `must be an object (a manikin track), got ${describe(value)}`);
  if (!('format' in value)) {
    throw new TrackFormatError('/format', `is required but missing (a track starts with "format": "${TRACK_FORMAT}")`);
  }
  if (value.format !== TRACK_FORMAT) {
    throw new TrackFormatError('/format', `must be "${TRACK_FORMAT}", got ${describe(value.format)}`);
  }
  if (!('version' in value)) throw new TrackFormatError('/version', 'is required but missing');
  const version = value.version;
  if (version === TRACK_VERSION) return;
  if (typeof version === 'number' && Number.isInteger(version)) {
    throw new TrackFormatError('/version', `unsupported version ${version} (this reader knows version ${TRACK_VERSION})`);
  }
  throw new TrackFormatError('/version', `must be ${TRACK_VERSION}, got ${describe(version)}`);
}

// --- step 2: finite numbers ---------------------------------------------------------------------

/** Deepest nesting of arrays and objects a track may have (its deepest field is 4 levels down). */
export const MAX_NESTING = 32;
const TOO_DEEP = `is nested deeper than ${MAX_NESTING} levels (no part of a track is)`;

function checkFinite(value: unknown, path: string, depth = 0): void {
  if (typeof value === 'number') {
    if (!Number.isFinite(value)) throw new TrackFormatError(path, `must be a finite number, got ${String(value)}`);
    return;
  }
  if (typeof value !== 'object' || value === null) return;
  if (depth >= MAX_NESTING) throw new TrackFormatError(path, TOO_DEEP);
  if (Array.isArray(value)) {
    for (let i = 0; i < value.length; i++) {
      const v: unknown = value[i];
      if (typeof v === 'number') {
        if (!Number.isFinite(v)) throw new TrackFormatError(`${path}/${i}`, `must be a finite number, got ${String(v)}`);
      } else if (typeof v === 'object' && v !== null) {
        checkFinite(v, `${path}/${i}`, depth + 1);
      }
    }
  } else if (isObject(value)) {
    for (const key of Object.keys(value).sort()) checkFinite(value[key], `${path}/${escapeSegment(key)}`, depth + 1);
  }
}

// --- step 3: the schema -------------------------------------------------------------------------

/** The schema's validator: ajv standalone code generated ahead of time (scripts/build-validators.mjs), so no code is compiled at run time (a strict CSP forbids it). */
interface SchemaValidator {
  (data: unknown): boolean;
  errors?: ErrorObject[] | null;
}

function schemaValidator(): SchemaValidator {
  return schemaValidate as SchemaValidator;
}

function schemaIssues(e: ErrorObject): Issue[] {
  const p = e.params as Record<string, unknown>;
  const at = e.instancePath;
  const value = e.data;
  switch (e.keyword) {
    case 'required':
      return [{ path: `${at}/${escapeSegment(String(p.missingProperty))}`, reason: 'is required but missing' }];
    case 'additionalProperties':
      return [
        { path: `${at}/${escapeSegment(String(p.additionalProperty))}`, reason: 'is not a property of the track format here' },
      ];
    case 'type':
      return [{ path: at, reason: `must be ${typeText(p.type as string | string[])}, got ${describe(value)}` }];
    case 'const':
      return [{ path: at, reason: `must be ${JSON.stringify(p.allowedValue)}, got ${describe(value)}` }];
    case 'enum': {
      const options = (p.allowedValues as unknown[]).map((v) => JSON.stringify(v)).join(', ');
      return [{ path: at, reason: `must be one of ${options}, got ${describe(value)}` }];
    }
    case 'minimum':
    case 'exclusiveMinimum':
    case 'maximum':
    case 'exclusiveMaximum': {
      const op = { minimum: '>=', exclusiveMinimum: '>', maximum: '<=', exclusiveMaximum: '<' }[e.keyword];
      return [{ path: at, reason: `must be ${op} ${String(p.limit)}, got ${describe(value)}` }];
    }
    case 'minItems':
      return [{ path: at, reason: `must have at least ${String(p.limit)} entries, got ${(value as unknown[]).length}` }];
    case 'maxItems':
      return [{ path: at, reason: `must have at most ${String(p.limit)} entries, got ${(value as unknown[]).length}` }];
    case 'minLength':
      return [{ path: at, reason: p.limit === 1 ? 'must not be empty' : `must have at least ${String(p.limit)} characters` }];
    case 'pattern':
      return [{ path: at, reason: `must match the pattern ${String(p.pattern)}, got ${describe(value)}` }];
    default:
      return [{ path: at, reason: `breaks the schema rule '${e.keyword}'` }];
  }
}

function checkSchema(value: unknown): void {
  const validate = schemaValidator();
  if (validate(value)) return;
  const issues = (validate.errors ?? []).flatMap(schemaIssues);
  issues.sort(compareIssues);
  const first = issues[0];
  if (first !== undefined) throw new TrackFormatError(first.path, first.reason);
}

// --- step 4: what the schema cannot say ---------------------------------------------------------

function checkCount(values: readonly unknown[], path: string, frames: number, perFrame: number): void {
  if (perFrame === 1) {
    if (values.length !== frames) {
      throw new TrackFormatError(path, `has ${values.length} entries, expected one per frame (${frames})`);
    }
  } else if (values.length !== perFrame * frames) {
    throw new TrackFormatError(
      path,
      `has ${values.length} numbers, expected ${perFrame} per frame x ${frames} frames = ${perFrame * frames}`,
    );
  }
}

function checkQuaternions(q: readonly number[], path: string, joints = 1): void {
  for (let k = 0; 4 * k < q.length; k++) {
    const x = q[4 * k]!;
    const y = q[4 * k + 1]!;
    const z = q[4 * k + 2]!;
    const w = q[4 * k + 3]!;
    const norm = Math.sqrt(x * x + y * y + z * z + w * w);
    if (Math.abs(norm - 1) <= QUATERNION_TOLERANCE) continue;
    const frame = Math.floor(k / joints);
    const joint = k % joints;
    const where = joints === 1 ? `frame ${frame}` : `frame ${frame}, joint ${joint} (${JOINT_NAMES[joint]})`;
    throw new TrackFormatError(
      `${path}/${4 * k}`,
      `${where}: quaternion (x, y, z, w) = (${x}, ${y}, ${z}, ${w}) has length ${round6(norm)}, ` +
        `not 1 (tolerance ${QUATERNION_TOLERANCE})`,
    );
  }
}

function checkPointTrack(t: PointTrack, path: string, frames: number): void {
  checkCount(t.positions, `${path}/positions`, frames, 3);
  if (t.rotations !== undefined) checkCount(t.rotations, `${path}/rotations`, frames, 4);
  if (t.valid !== undefined) checkCount(t.valid, `${path}/valid`, frames, 1);
  if (t.rotations !== undefined) checkQuaternions(t.rotations, `${path}/rotations`);
}

const ABSOLUTE = /^([/\\]|[A-Za-z]:)/;

function checkSemantics(track: Track): void {
  const { frames, times } = track;
  checkCount(times, '/times', frames, 1);
  for (let i = 0; i < times.length; i++) {
    // The runtime's bound on a frame's time (tracker-input.ts MAX_TIME).
    if (Math.abs(times[i]!) > MAX_TIME) {
      throw new TrackFormatError(`/times/${i}`, `frame ${i}: time ${times[i]} s is beyond ${MAX_TIME} s (times are seconds within 1e9 of zero)`);
    }
    if (i > 0 && !(times[i]! > times[i - 1]!)) {
      throw new TrackFormatError(
        `/times/${i}`,
        `frame ${i}: time ${times[i]} s is not after frame ${i - 1}'s ${times[i - 1]} s (times must strictly increase)`,
      );
    }
  }
  for (const name of ['head', 'left', 'right'] as const) checkPointTrack(track[name], `/${name}`, frames);
  if (track.feet !== undefined) {
    for (const side of ['left', 'right'] as const) checkPointTrack(track.feet[side], `/feet/${side}`, frames);
  }
  if (track.pelvis !== undefined) checkPointTrack(track.pelvis, '/pelvis', frames);
  const gt = track.groundTruth;
  if (gt !== undefined) {
    // jointNames: fixed by the schema (each entry a const); nothing further to check.
    checkCount(gt.positions, '/groundTruth/positions', frames, 3 * JOINT_COUNT);
    checkCount(gt.localRotations, '/groundTruth/localRotations', frames, 4 * JOINT_COUNT);
    if (gt.contacts !== undefined) {
      for (const side of ['left', 'right'] as const) {
        checkCount(gt.contacts[side], `/groundTruth/contacts/${side}`, frames, 1);
      }
    }
    checkQuaternions(gt.localRotations, '/groundTruth/localRotations', JOINT_COUNT);
  }
  const { source, licence } = track;
  if (source.file !== undefined && ABSOLUTE.test(source.file)) {
    throw new TrackFormatError(
      '/source/file',
      `must be relative to the data set's root, not an absolute path, got ${describe(source.file)}`,
    );
  }
  if (source.frameRange !== undefined) {
    const [start, end] = source.frameRange;
    if (!(start < end)) {
      throw new TrackFormatError('/source/frameRange', `must be [start, end) with start < end, got [${start}, ${end}]`);
    }
  }
  if (licence.id.toUpperCase().startsWith('CC-BY') && licence.attribution.trim() === '') {
    throw new TrackFormatError('/licence/attribution', `must not be empty: ${licence.id} requires attribution`);
  }
}

// --- public API ---------------------------------------------------------------------------------

/**
 * Checks that `value` (parsed JSON, or a track built in memory) is a valid track and returns it
 * typed. Throws `TrackFormatError` at the first problem.
 */
export function validateTrack(value: unknown): Track {
  checkHeader(value);
  checkFinite(value, '');
  checkSchema(value);
  const track = value as unknown as Track;
  checkSemantics(track);
  return track;
}

/** Whether brackets outside strings open deeper than MAX_NESTING anywhere in `text` (one pass). */
function nestedTooDeep(text: string): boolean {
  let depth = 0;
  let inString = false;
  for (let i = 0; i < text.length; i++) {
    const c = text.charCodeAt(i);
    if (inString) {
      if (c === 0x5c) i++; // an escape: skip the next character
      else if (c === 0x22) inString = false;
    } else if (c === 0x22) inString = true;
    else if (c === 0x5b || c === 0x7b) {
      if (++depth > MAX_NESTING) return true;
    } else if (c === 0x5d || c === 0x7d) depth--;
  }
  return false;
}

/**
 * Parses and validates the text of a track file. Text that is not JSON throws a
 * `TrackFormatError` (path "") with the line, column and offset of the syntax error.
 */
export function parseTrack(text: string): Track {
  // Before JSON.parse, which takes seconds over a few megabytes nested tens of thousands deep
  // (and with the depth bounded, neither it nor the syntax-error locator below can overflow).
  if (nestedTooDeep(text)) throw new TrackFormatError('', `is nested too deeply to read (no part of a track is deeper than ${MAX_NESTING} levels)`);
  let value: unknown;
  try {
    value = JSON.parse(text);
  } catch (e) {
    const found = locateJsonError(text);
    const native = e instanceof Error ? e.message : String(e);
    if (found === null) throw new TrackFormatError('', `not valid JSON: ${native}`);
    const { line, column } = lineColumn(text, found.offset);
    throw new TrackFormatError('', `not valid JSON at line ${line}, column ${column} (offset ${found.offset}): ${found.reason}`);
  }
  return validateTrack(value);
}

export interface StringifyOptions {
  /** Round every non-integer number to this many decimal places first (6: micrometres, microseconds). */
  decimals?: number;
}

/**
 * Validates `track` and writes it as compact JSON (validating the rounded track when
 * `decimals` is given, so rounding cannot produce a bad file).
 */
export function stringifyTrack(track: Track, options: StringifyOptions = {}): string {
  const { decimals } = options;
  let out: unknown = track;
  if (decimals !== undefined) {
    const scale = 10 ** decimals;
    out = JSON.parse(
      JSON.stringify(track, (_key, v: unknown) =>
        typeof v === 'number' && Number.isFinite(v) && !Number.isInteger(v) ? Math.round(v * scale) / scale : v,
      ),
    );
  }
  validateTrack(out);
  return JSON.stringify(out);
}

/** A tracker's or point track's arrays as Float32Arrays (rotations null when absent). */
export function trackerArrays(t: PointTrack): {
  positions: Float32Array;
  rotations: Float32Array | null;
  valid: readonly boolean[] | null;
} {
  return {
    positions: Float32Array.from(t.positions),
    rotations: t.rotations === undefined ? null : Float32Array.from(t.rotations),
    valid: t.valid ?? null,
  };
}

// --- locating a JSON syntax error (only run when JSON.parse has failed) -------------------------

class SyntaxAt {
  constructor(
    readonly offset: number,
    readonly reason: string,
  ) {}
}

function locateJsonError(text: string): { offset: number; reason: string } | null {
  let i = 0;
  const n = text.length;
  const skip = () => {
    while (i < n && (text[i] === ' ' || text[i] === '\t' || text[i] === '\n' || text[i] === '\r')) i++;
  };
  const fail = (reason: string, at = i): never => {
    throw new SyntaxAt(at, reason);
  };
  const string = () => {
    const start = i;
    i++; // opening quote
    for (;;) {
      if (i >= n) fail('unterminated string', start);
      const c = text.charCodeAt(i);
      if (c === 0x22) {
        i++;
        return;
      }
      if (c < 0x20) fail('control character in a string');
      if (c === 0x5c) {
        const e = text[i + 1];
        if (e === 'u') {
          if (!/^[0-9a-fA-F]{4}$/.test(text.slice(i + 2, i + 6))) fail('invalid \\u escape');
          i += 6;
        } else if (e !== undefined && '"\\/bfnrt'.includes(e)) {
          i += 2;
        } else {
          fail('invalid escape');
        }
      } else {
        i++;
      }
    }
  };
  const value = (): void => {
    skip();
    if (i >= n) fail('expected a value, got the end of the text');
    const c = text[i]!;
    if (c === '{') {
      i++;
      skip();
      if (text[i] === '}') {
        i++;
        return;
      }
      for (;;) {
        skip();
        if (text[i] !== '"') fail('expected a property name in double quotes');
        string();
        skip();
        if (text[i] !== ':') fail("expected ':' after the property name");
        i++;
        value();
        skip();
        if (text[i] === ',') {
          i++;
          continue;
        }
        if (text[i] === '}') {
          i++;
          return;
        }
        fail("expected ',' or '}'");
      }
    }
    if (c === '[') {
      i++;
      skip();
      if (text[i] === ']') {
        i++;
        return;
      }
      for (;;) {
        value();
        skip();
        if (text[i] === ',') {
          i++;
          continue;
        }
        if (text[i] === ']') {
          i++;
          return;
        }
        fail("expected ',' or ']'");
      }
    }
    if (c === '"') return string();
    for (const literal of ['true', 'false', 'null']) {
      if (text.startsWith(literal, i)) {
        i += literal.length;
        return;
      }
    }
    const m = /^-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][-+]?[0-9]+)?/.exec(text.slice(i, i + 400));
    if (m === null) fail(`expected a value, got ${JSON.stringify(c)}`);
    i += m![0].length;
  };
  try {
    value();
    skip();
    if (i < n) fail('unexpected text after the JSON value');
  } catch (e) {
    if (e instanceof SyntaxAt) return { offset: e.offset, reason: e.reason };
    throw e;
  }
  return null;
}

function lineColumn(text: string, offset: number): { line: number; column: number } {
  let line = 1;
  let lineStart = 0;
  for (let i = 0; i < offset && i < text.length; i++) {
    if (text.charCodeAt(i) === 0x0a) {
      line++;
      lineStart = i + 1;
    }
  }
  return { line, column: offset - lineStart + 1 };
}
