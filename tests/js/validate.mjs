// Validate a .glb or .gltf file with the Khronos glTF-Validator and print the
// report as JSON on stdout.
//
//   node validate.mjs ASSET [--max-issues N]
//
// Exit code 0 whenever a report was produced (whatever its issues say: the
// caller judges them); 2 for bad arguments or an unreadable file; 3 when the
// validator itself rejected the input (e.g. unrecognised format) -- in that
// case a JSON object {"fatal": "..."} is printed instead of a report.
import fs from 'node:fs/promises';
import path from 'node:path';
import validator from 'gltf-validator';

const args = process.argv.slice(2);
let maxIssues = 0; // 0 = unlimited
const files = [];
for (let i = 0; i < args.length; i++) {
  if (args[i] === '--max-issues') maxIssues = Number(args[++i]);
  else files.push(args[i]);
}
if (files.length !== 1) {
  console.error('usage: node validate.mjs ASSET [--max-issues N]');
  process.exit(2);
}
const fullpath = path.resolve(files[0]);
let bytes;
try {
  bytes = new Uint8Array(await fs.readFile(fullpath));
} catch (err) {
  console.error(String(err));
  process.exit(2);
}

const options = {
  uri: path.basename(fullpath),
  maxIssues,
  writeTimestamp: false,
  // Resolves buffers/images referenced by URI (for .gltf, or a GLB that
  // references external files) relative to the asset's folder.
  externalResourceFunction: async (uri) => {
    const p = path.resolve(path.dirname(fullpath), decodeURIComponent(uri));
    try {
      return new Uint8Array(await fs.readFile(p));
    } catch (err) {
      throw String(err);
    }
  },
};
const ext = path.extname(fullpath).toLowerCase();
if (ext === '.gltf') options.format = 'gltf';
else if (ext === '.glb') options.format = 'glb';

try {
  const report = await validator.validateBytes(bytes, options);
  process.stdout.write(JSON.stringify(report, null, 1) + '\n');
} catch (err) {
  process.stdout.write(JSON.stringify({ fatal: String(err) }) + '\n');
  process.exit(3);
}
