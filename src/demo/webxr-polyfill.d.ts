// webxr-polyfill ships no types: the demo only constructs it.
declare module 'webxr-polyfill' {
  export default class WebXRPolyfill {
    constructor(config?: Record<string, unknown>);
  }
}
