// woodbake's driver of the Basis Universal encoder (basis_encoder.wasm, see NOTICE): one image per run.
//   node encode.mjs JOB.json
// JOB: {"input": raw RGBA8 file, "width", "height", "output": .ktx2 file, "codec": "etc1s" | "uastc",
//       "srgb": bool, "normal": bool, "quality": 1-255 (ETC1S), "compression": 0-6 (ETC1S), "level": 0-4 (UASTC),
//       "zstd": bool (UASTC)}
// Writes the KTX2 file (full mip chain) and prints nothing on success; one line on stderr and exit 1 otherwise.
import { readFileSync, writeFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import BASIS from "./basis_encoder.mjs";

const fail = (msg) => { process.stderr.write(`${msg}\n`); process.exit(1); };
try {
  const job = JSON.parse(readFileSync(process.argv[2], "utf8"));
  const here = dirname(fileURLToPath(import.meta.url));
  const basis = await BASIS({ wasmBinary: readFileSync(join(here, "basis_encoder.wasm")),
                              print: () => {}, printErr: () => {} });
  basis.initializeBasis();
  const enc = new basis.BasisEncoder();
  const rgba = new Uint8Array(readFileSync(job.input));
  if (rgba.length !== job.width * job.height * 4) fail(`expected ${job.width}x${job.height} RGBA8, got ${rgba.length} bytes`);
  enc.setDebug(false);
  enc.setCreateKTX2File(true);
  enc.setMipGen(true);                                  // the full chain, down to 1x1
  enc.setCheckForAlpha(false);
  enc.setKTX2AndBasisSRGBTransferFunc(!!job.srgb);      // the DFD's transfer function: sRGB colour, linear data
  enc.setPerceptual(!!job.srgb);                        // error measured in sRGB for colour, per channel for data
  enc.setMipSRGB(!!job.srgb);                           // colour mips averaged in linear light, data as numbers
  if (job.normal) enc.setNormalMapPreset();
  if (!enc.setSliceSourceImage(0, rgba, job.width, job.height, 0)) fail("the encoder refused the image");
  if (job.codec === "uastc") {
    enc.setUASTC(true);
    enc.setPackUASTCFlags(job.level);
    enc.setKTX2UASTCSupercompression(!!job.zstd);
  } else {
    enc.setUASTC(false);
    enc.setQualityLevel(job.quality);
    enc.setETC1SCompressionLevel(job.compression);
  }
  const out = new Uint8Array(Math.ceil(job.width * job.height * 4 * 4 / 3) + 65536);
  const n = enc.encode(out);
  enc.delete();
  if (!n) fail("the Basis Universal encoder failed (image too large for the WebAssembly build?)");
  writeFileSync(job.output, out.subarray(0, n));
} catch (err) {
  fail(`${err && err.message ? err.message : err}`.split("\n")[0]);
}
