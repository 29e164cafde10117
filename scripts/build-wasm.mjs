#!/usr/bin/env node
// Builds the wasm-ik crate for wasm32-unknown-unknown and places the module where the
// TypeScript wrapper (src/ik/) and Vite pick it up. Adds the wasm target when rustup lacks it.
import { execFileSync } from 'node:child_process';
import { copyFileSync, statSync } from 'node:fs';
import { fileURLToPath } from 'node:url';

const root = fileURLToPath(new URL('..', import.meta.url));
const target = 'wasm32-unknown-unknown';

function run(cmd, args, opts = {}) {
  return execFileSync(cmd, args, { cwd: root, stdio: ['ignore', 'pipe', 'inherit'], encoding: 'utf8', ...opts });
}

try {
  const installed = run('rustup', ['target', 'list', '--installed']);
  if (!installed.split('\n').includes(target)) {
    console.log(`build-wasm: adding the ${target} target with rustup`);
    run('rustup', ['target', 'add', target], { stdio: 'inherit' });
  }
} catch (err) {
  console.error(`build-wasm: rustup is needed to add the ${target} target (install Rust with rustup): ${err.message}`);
  process.exit(1);
}

// From inside the crate, so that wasm-ik/.cargo/config.toml (the SIMD flag) applies.
run('cargo', ['build', '--release', '--lib', '--target', target], { cwd: `${root}wasm-ik`, stdio: 'inherit' });
const built = `${root}wasm-ik/target/${target}/release/wasm_ik.wasm`;
const out = `${root}src/ik/wasm-ik.wasm`;
copyFileSync(built, out);
console.log(`build-wasm: src/ik/wasm-ik.wasm (${(statSync(out).size / 1024).toFixed(1)} KiB)`);
