/** manikin-web: full-body avatars from a VR headset and two hands. */
export * from './body/skeleton.js';
export * from './body/range-of-motion.js';
export * from './body/body-model.js';
export { SPEC, INPUT, OUTPUT, STATE, BODY_INPUT, BODY_OUTPUT, SolveFlags } from './ik/abi.js';
export { SolverError, SolverLoadError } from './ik/solver-error.js';
export { LimbSolver, LimbBatch, LimbInput, LimbResult, LimbState, BodyInput, BodyResult } from './ik/limb-solver.js';
export type { SolverSource, LimbReach, LimbPoseInput } from './ik/limb-solver.js';
export { HAND_DEVICES, HEAD_DEVICES, QUATERNION_TOLERANCE, TRACK_FORMAT, TRACK_SCHEMA, TRACK_VERSION, TrackFormatError, parseTrack, stringifyTrack, trackerArrays, validateTrack } from './tracks/index.js';
export type { BoneLengths, GroundTruth, HandDevice, HeadDevice, PointTrack, StringifyOptions, Track, TrackBody, TrackLabels, TrackLicence, TrackSource, TrackerTrack } from './tracks/index.js';
export { TrackPlayer, TrackSample } from './tracks/index.js';
export type { TrackerName } from './tracks/index.js';
export { TrackRecorder } from './tracks/index.js';
export type { RecordedPose, RecorderDevices } from './tracks/index.js';
