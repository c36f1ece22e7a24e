// Decode a KTX2 file with the Basis Universal transcoder that ships in the three package
// (three/examples/jsm/libs/basis: what three.js's KTX2Loader runs in the browser), independent of the encoder.
//   node ktx2_decode.mjs FILE.ktx2 OUT_PREFIX
// Writes OUT_PREFIX.<level>.rgba (RGBA8 of every mip level) and prints one JSON line:
// {"width", "height", "levels", "uastc", "sizes": [[w, h], ...], "gpu_bytes": {format: bytes of every level}}
// (gpu_bytes: what the file transcodes to for the GPU, BC7, BC1, ETC1 or ASTC 4x4, and RGBA8).
import { createRequire } from "node:module";
import { readFileSync, writeFileSync } from "node:fs";
import { dirname } from "node:path";
const require = createRequire(import.meta.url);
const dir = "three/examples/jsm/libs/basis/";
// The transcoder is an Emscripten script (module.exports = BASIS) inside a "type": "module" package:
// evaluated as the CommonJS it is.
const mod = { exports: {} };
const script = require.resolve(dir + "basis_transcoder.js");
new Function("module", "exports", "require", "__dirname", "__filename", readFileSync(script, "utf8"))(
  mod, mod.exports, require, dirname(script), script);
const BASIS = mod.exports;
const wasmBinary = readFileSync(require.resolve(dir + "basis_transcoder.wasm"));
const [, , file, prefix] = process.argv;
const basis = await BASIS({ wasmBinary });
basis.initializeBasis();
const ktx = new basis.KTX2File(new Uint8Array(readFileSync(file)));
if (!ktx.isValid()) { process.stderr.write("not a valid KTX2 file\n"); process.exit(1); }
if (!ktx.startTranscoding()) { process.stderr.write("startTranscoding failed\n"); process.exit(1); }
const RGBA32 = 13;   // transcoder_texture_format::cTFRGBA32
const GPU = { etc1: 0, bc1: 2, bc7: 6, astc4x4: 10, rgba8: RGBA32 };   // cTFETC1_RGB, cTFBC1_RGB, cTFBC7_RGBA, cTFASTC_4x4_RGBA
const levels = ktx.getLevels();
const sizes = [];
const gpu_bytes = {};
for (const [name, fmt] of Object.entries(GPU)) {
  gpu_bytes[name] = 0;
  for (let level = 0; level < levels; level++) gpu_bytes[name] += ktx.getImageTranscodedSizeInBytes(level, 0, 0, fmt);
}
for (let level = 0; level < levels; level++) {
  const info = ktx.getImageLevelInfo(level, 0, 0);
  const dst = new Uint8Array(ktx.getImageTranscodedSizeInBytes(level, 0, 0, RGBA32));
  if (!ktx.transcodeImage(dst, level, 0, 0, RGBA32, 0, -1, -1)) {
    process.stderr.write(`transcoding level ${level} failed\n`); process.exit(1);
  }
  writeFileSync(`${prefix}.${level}.rgba`, dst);
  sizes.push([info.origWidth, info.origHeight]);
}
console.log(JSON.stringify({ width: ktx.getWidth(), height: ktx.getHeight(), levels, uastc: !!ktx.isUASTC(), sizes,
                             gpu_bytes }));
ktx.close(); ktx.delete();
