import { defineConfig } from 'vitest/config';

// Threaded onnxruntime-web needs cross-origin isolation, in dev and in preview alike.
const isolation = {
  'Cross-Origin-Opener-Policy': 'same-origin',
  'Cross-Origin-Embedder-Policy': 'require-corp',
};

export default defineConfig({
  server: { headers: isolation },
  preview: { headers: isolation },
  build: { outDir: 'dist-demo', target: 'es2022' },
  optimizeDeps: { exclude: ['onnxruntime-web'] },
  test: {
    include: ['tests/**/*.test.ts'],
    globalSetup: ['tests/build-lib.setup.ts'],
    testTimeout: 60_000,
  },
});
