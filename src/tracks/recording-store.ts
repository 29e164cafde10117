/**
 * Recordings that survive a crash: a recording in progress saved to IndexedDB in chunks as it
 * goes (a RecordingSaver flushes the frames recorded since the last flush, every 250 ms by
 * default), so that a crash, a reload or a session that ends without "Stop" loses at most the
 * last flush interval. `unfinished()` lists what was never finished; `restore(id)` reads one
 * back as a validated track. Browser only (IndexedDB); `RecordingStore.open` rejects where there
 * is none (some private modes), and a recorder without a store still records in memory.
 */
import type { Track, TrackBody, TrackLicence, TrackSource } from './track-format.js';
import { TrackRecorder, type RecorderDevices, type RecordingChunk } from './track-recorder.js';

export const RECORDING_DB = 'manikin-recordings';
const DB_VERSION = 1;

/** What a recording's track needs besides its frames (known when it starts). */
export interface RecordingInfo {
  body: TrackBody;
  source: TrackSource;
  licence: TrackLicence;
}

export interface UnfinishedRecording {
  id: string;
  /** Date.now() when the recording started. */
  started: number;
  /** Frames saved. */
  frames: number;
  /** Seconds of motion saved (last time minus first). */
  seconds: number;
}

interface RecordingRow extends RecordingInfo {
  id: string;
  started: number;
  devices: RecorderDevices;
  frames: number;
  first: number;
  last: number;
}

function request<T>(r: IDBRequest<T>): Promise<T> {
  return new Promise((resolve, reject) => {
    r.onsuccess = () => resolve(r.result);
    r.onerror = () => reject(r.error ?? new Error('IndexedDB request failed'));
  });
}

function done(tx: IDBTransaction): Promise<void> {
  return new Promise((resolve, reject) => {
    tx.oncomplete = () => resolve();
    tx.onerror = () => reject(tx.error ?? new Error('IndexedDB transaction failed'));
    tx.onabort = () => reject(tx.error ?? new Error('IndexedDB transaction aborted'));
  });
}

export class RecordingStore {
  /** The rows of the recordings begun here (written whole with each chunk). */
  private readonly _rows = new Map<string, RecordingRow>();

  private constructor(private readonly _db: IDBDatabase) {}

  /** Open (or create) the store; rejects where IndexedDB is missing or refused. */
  static async open(name = RECORDING_DB): Promise<RecordingStore> {
    if (typeof indexedDB === 'undefined') throw new Error('RecordingStore: this browser has no IndexedDB (recordings stay in memory until Stop)');
    const open = indexedDB.open(name, DB_VERSION);
    open.onupgradeneeded = () => {
      const db = open.result;
      if (!db.objectStoreNames.contains('recordings')) db.createObjectStore('recordings', { keyPath: 'id' });
      if (!db.objectStoreNames.contains('chunks')) db.createObjectStore('chunks', { keyPath: ['id', 'from'] });
    };
    return new RecordingStore(await request(open));
  }

  /** A new recording; its id. */
  async begin(devices: RecorderDevices, info: RecordingInfo): Promise<string> {
    const id = `${Date.now().toString(36)}-${Math.random().toString(36).slice(2, 8)}`;
    const tx = this._db.transaction('recordings', 'readwrite');
    const row: RecordingRow = { id, started: Date.now(), devices, ...info, frames: 0, first: Number.NaN, last: Number.NaN };
    tx.objectStore('recordings').put(row);
    await done(tx);
    this._rows.set(id, row);
    return id;
  }

  /**
   * Save a chunk (frames chunk.from onward) of recording `id` with its totals, in one
   * transaction and without a read (the caller keeps the count: `chunk.from` must be the frames
   * saved before, as RecordingSaver does).
   */
  async append(id: string, chunk: RecordingChunk, totals: { frames: number; first: number; last: number }): Promise<void> {
    if (chunk.times.length === 0) return;
    // Relaxed: committed once the OS has the data (no flush to disk per chunk, which costs most of
    // a write on a busy disk); a crashed page or browser keeps it, a power cut may not.
    const tx = this._db.transaction(['recordings', 'chunks'], 'readwrite', { durability: 'relaxed' });
    tx.objectStore('chunks').put({ id, ...chunk });
    const row = this._rows.get(id);
    if (!row) throw new Error(`RecordingStore.append: recording ${id} was not begun here`);
    Object.assign(row, totals);
    tx.objectStore('recordings').put(row);
    await done(tx);
  }

  /** Forget recording `id` (it was stopped and kept, recovered, or discarded). */
  async finish(id: string): Promise<void> {
    const tx = this._db.transaction(['recordings', 'chunks'], 'readwrite');
    tx.objectStore('recordings').delete(id);
    tx.objectStore('chunks').delete(IDBKeyRange.bound([id, 0], [id, Infinity]));
    await done(tx);
  }

  /** Recordings begun and never finished, oldest first (those with no frame saved are dropped). */
  async unfinished(): Promise<UnfinishedRecording[]> {
    const tx = this._db.transaction('recordings', 'readonly');
    const rows = (await request(tx.objectStore('recordings').getAll())) as RecordingRow[];
    const empty = rows.filter((r) => r.frames === 0);
    for (const r of empty) await this.finish(r.id);
    return rows
      .filter((r) => r.frames > 0)
      .sort((a, b) => a.started - b.started)
      .map((r) => ({ id: r.id, started: r.started, frames: r.frames, seconds: r.last - r.first }));
  }

  /** Recording `id` as a validated track (the frames saved). */
  async restore(id: string): Promise<Track> {
    const tx = this._db.transaction(['recordings', 'chunks'], 'readonly');
    const row = (await request(tx.objectStore('recordings').get(id))) as RecordingRow | undefined;
    if (!row) throw new Error(`RecordingStore.restore: no recording ${id}`);
    const chunks = (await request(tx.objectStore('chunks').getAll(IDBKeyRange.bound([id, 0], [id, Infinity])))) as RecordingChunk[];
    const recorder = new TrackRecorder(row.devices);
    for (const c of chunks.sort((a, b) => a.from - b.from)) recorder.pushChunk(c);
    return recorder.toTrack({ body: row.body, source: row.source, licence: row.licence });
  }

  close(): void {
    this._db.close();
  }
}

/**
 * Saves a recorder's new frames to a store at most every `intervalMs` (writes one after another;
 * a failed write is reported once through `onError` and the recording goes on in memory). A
 * timer flushes, and so does `frameAdded()` when the interval has passed: on a busy page the
 * timer runs late (its turn comes between long frames), the frame loop does not. A write that
 * ends after the interval is followed at once by the next, so a slow store costs one write's
 * time, not a write and a wait for the timer.
 */
export class RecordingSaver {
  private _id: Promise<string> | null = null;
  private _saved = 0;
  private _writing: Promise<void> = Promise.resolve();
  private _timer: ReturnType<typeof setInterval> | null = null;
  private _failed = false;
  private _inFlight = false;
  private _first: number | undefined;
  /** performance.now() when the last write began. */
  private _lastStart = Number.NEGATIVE_INFINITY;

  constructor(
    private readonly _store: RecordingStore,
    private readonly _recorder: () => TrackRecorder | null,
    private readonly _info: () => RecordingInfo,
    private readonly _onError: (e: Error) => void = () => {},
    private readonly _intervalMs = 250,
  ) {
    this._timer = setInterval(() => void this.flush(), _intervalMs);
  }

  /** The recorder took a frame: flush if the interval has passed since the last write began. */
  frameAdded(): void {
    if (this._timer !== null && performance.now() - this._lastStart >= this._intervalMs) void this.flush();
  }

  /** Frames saved so far. */
  get saved(): number {
    return this._saved;
  }

  /**
   * Save the frames recorded since the last write. While a write is in flight this does nothing
   * (the next flush takes everything new in one chunk), so a slow disk makes chunks bigger, not
   * a queue of writes that a crash would lose.
   */
  flush(): Promise<void> {
    const rec = this._recorder();
    if (!rec || this._failed || this._inFlight || rec.frames <= this._saved) return this._writing;
    const chunk = rec.chunk(this._saved);
    const totals = { frames: rec.frames, first: this._first ?? chunk.times[0]!, last: chunk.times[chunk.times.length - 1]! };
    this._first = totals.first;
    this._id ??= this._store.begin(rec.devices, this._info());
    const id = this._id;
    this._inFlight = true;
    this._lastStart = performance.now();
    this._writing = (async () => {
      try {
        await this._store.append(await id, chunk, totals);
        this._saved = totals.frames;
      } catch (e) {
        this._failed = true;
        this._onError(e instanceof Error ? e : new Error(String(e)));
      } finally {
        this._inFlight = false;
      }
    })();
    const writing = this._writing;
    // A write slower than the interval: the frames that came meanwhile go at once.
    return writing.then(() => (this._writing === writing ? this.frameAdded() : undefined));
  }

  /** The recording was stopped and kept elsewhere: stop saving and forget it in the store. */
  async finish(): Promise<void> {
    this.stop();
    await this._writing;
    if (this._id) await this._store.finish(await this._id).catch(() => {});
  }

  /** Stop the timer (the saved frames stay in the store, unfinished). */
  stop(): void {
    if (this._timer !== null) clearInterval(this._timer);
    this._timer = null;
  }
}
