// Validates GLB files with the Khronos glTF-Validator; exits non-zero when
// any file has an error. Usage: node validate.mjs FILE.glb...
import { readFileSync } from 'node:fs';
import validator from 'gltf-validator';

let failed = false;
for (const path of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(path)), { uri: path });
  const { numErrors, numWarnings, numInfos } = report.issues;
  console.log(`${path}: ${numErrors} errors, ${numWarnings} warnings, ${numInfos} infos`);
  for (const m of report.issues.messages.slice(0, 10)) {
    console.log(`  [${m.severity}] ${m.code}: ${m.message} ${m.pointer ?? ''}`);
  }
  if (numErrors > 0) failed = true;
}
process.exit(failed ? 1 : 0);
