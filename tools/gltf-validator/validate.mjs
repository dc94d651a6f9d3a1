// Validates glTF/GLB files with the Khronos glTF validator.
// Usage: node validate.mjs FILE...   Prints one JSON line per file; exits 1
// when any file has an error (warnings and infos are reported, not fatal).
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

let failed = false;
for (const file of process.argv.slice(2)) {
  const bytes = new Uint8Array(await readFile(file));
  const report = await validator.validateBytes(bytes, { maxIssues: 50 });
  const { numErrors, numWarnings, numInfos, messages } = report.issues;
  const errors = messages.filter((m) => m.severity === 0).slice(0, 10);
  console.log(JSON.stringify({ file, numErrors, numWarnings, numInfos, errors }));
  if (numErrors > 0) failed = true;
}
process.exit(failed ? 1 : 0);
