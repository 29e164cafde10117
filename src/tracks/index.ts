/** The track format (docs/track-format.md): types, validation, parsing and writing. */
export {
  HAND_DEVICES,
  HEAD_DEVICES,
  QUATERNION_TOLERANCE,
  TRACK_FORMAT,
  TRACK_SCHEMA,
  TRACK_VERSION,
  TrackFormatError,
  parseTrack,
  stringifyTrack,
  trackerArrays,
  validateTrack,
} from './track-format.js';
export type {
  BoneLengths,
  GroundTruth,
  HandDevice,
  HeadDevice,
  PointTrack,
  StringifyOptions,
  Track,
  TrackBody,
  TrackLabels,
  TrackLicence,
  TrackSource,
  TrackerTrack,
} from './track-format.js';
export { TrackPlayer, TrackSample } from './track-player.js';
export type { TrackerName } from './track-player.js';
export { TrackRecorder } from './track-recorder.js';
export type { RecordedPose, RecorderDevices, RecordingChunk } from './track-recorder.js';
export { RECORDING_DB, RecordingSaver, RecordingStore } from './recording-store.js';
export type { RecordingInfo, UnfinishedRecording } from './recording-store.js';
