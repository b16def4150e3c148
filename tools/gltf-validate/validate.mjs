#!/usr/bin/env node
// Validates glTF 2.0 files (.glb or .gltf) with the Khronos glTF validator.
//
// Usage: node tools/gltf-validate/validate.mjs [--fail-on-infos] FILE...
//
// Prints the report summary (numErrors, numWarnings, numInfos, numHints) and
// every message with its code, severity and JSON pointer. Exits with
//   0  when no file has an error or a warning (nor an info, with --fail-on-infos),
//   1  when some file has one,
//   2  on bad usage, an unreadable file or a file the validator rejects outright.
//
// Install the validator first: npm ci --prefix tools/gltf-validate

import { readFile } from 'node:fs/promises';
import { basename } from 'node:path';
import * as validator from 'gltf-validator';

const SEVERITY = ['error', 'warning', 'info', 'hint'];

const args = process.argv.slice(2);
const failOnInfos = args.includes('--fail-on-infos');
const files = args.filter((a) => a !== '--fail-on-infos');
if (files.length === 0 || files.some((f) => f.startsWith('--'))) {
  console.error('usage: node tools/gltf-validate/validate.mjs [--fail-on-infos] FILE...');
  process.exit(2);
}

let status = 0;
for (const file of files) {
  let bytes;
  try {
    bytes = new Uint8Array(await readFile(file));
  } catch (err) {
    console.error(`${file}: cannot read: ${err.message}`);
    status = 2;
    continue;
  }
  let report;
  try {
    report = await validator.validateBytes(bytes, {
      uri: basename(file),
      maxIssues: 0,
      writeTimestamp: false,
    });
  } catch (err) {
    // The validator rejects input it cannot even recognise as glTF or GLB.
    console.error(`${file}: validator rejected the file: ${err}`);
    status = 2;
    continue;
  }
  const issues = report.issues;
  console.log(
    `${file}: validator ${report.validatorVersion}: ` +
      `numErrors=${issues.numErrors} numWarnings=${issues.numWarnings} ` +
      `numInfos=${issues.numInfos} numHints=${issues.numHints}` +
      (issues.truncated ? ' (truncated)' : ''),
  );
  for (const m of issues.messages) {
    const severity = SEVERITY[m.severity] ?? `severity ${m.severity}`;
    const where = m.pointer ?? (m.offset !== undefined ? `byte ${m.offset}` : '');
    console.log(`  ${severity} ${m.code} ${where}: ${m.message}`);
  }
  const failed =
    issues.numErrors > 0 || issues.numWarnings > 0 || (failOnInfos && issues.numInfos > 0);
  if (failed && status === 0) {
    status = 1;
  }
}
process.exit(status);
