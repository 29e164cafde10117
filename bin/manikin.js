#!/usr/bin/env node
// The manikin command line (its commands: src/cli/program.ts).
import { manikinProgram } from '../dist/cli/program.js';

manikinProgram()
  .parseAsync()
  .catch((err) => {
    console.error(`manikin: ${err.message}`);
    process.exit(1);
  });
