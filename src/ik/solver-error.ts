import { ERROR_MESSAGES } from './abi.js';

/** A solver call refused its input: `code` is the module's error code, `item` the batch item. */
export class SolverError extends Error {
  override readonly name = 'SolverError';
  constructor(
    readonly call: string,
    readonly code: number,
    readonly item?: string,
  ) {
    super(`LimbSolver.${call}: ${item ? `${item}: ` : ''}${ERROR_MESSAGES[code] ?? `unknown error code ${code}`}`);
  }
}

/** The wasm module could not be loaded or is not the module this wrapper expects. */
export class SolverLoadError extends Error {
  override readonly name = 'SolverLoadError';
  constructor(message: string, options?: { cause?: unknown }) {
    super(`LimbSolver.load: ${message}`, options);
  }
}
