// Reads an SRBF model file (proto/model-format.md, `btf-srbf-model` version 1) in the browser, for the
// preview: the header, and every level's planes as a typed array that WebGL uploads as it is (fp32:
// Float32Array, fp16: Uint16Array of IEEE halves). The layout and the refusals follow
// compute/model/model_file.cpp's reader; the XXH3 checksum is not verified here (the file came from
// the server that wrote and verified it, over one TCP connection).

const MAGIC = "BTFSRBF\0";
const align = (n) => Math.ceil(n / 16) * 16;

export function readModel(buffer) {
  const bytes = new Uint8Array(buffer);
  const view = new DataView(buffer);
  const fail = (what) => {
    throw new Error(`the model file ${what}`);
  };
  if (bytes.length < 24) fail(`is truncated (${bytes.length} bytes)`);
  if (String.fromCharCode(...bytes.subarray(0, 8)) !== MAGIC) fail("is not an SRBF model (wrong magic)");
  const version = view.getUint32(8, true);
  if (version !== 1) fail(`has format version ${version}, this page reads version 1`);
  const headerLength = view.getUint32(12, true);
  if (16 + headerLength + 8 > bytes.length) fail(`is truncated (the header says ${headerLength} bytes)`);
  const header = JSON.parse(new TextDecoder().decode(bytes.subarray(16, 16 + headerLength)));
  for (const key of ["lobes", "modes", "planes", "levels", "precision"])
    if (!(key in header)) fail(`header lacks "${key}"`);
  if (header.planes !== 1 + header.lobes * (1 + header.modes)) fail(`header's plane count ${header.planes} is not 1 + J (1 + K)`);
  const half = header.precision === "fp16";
  const valueBytes = half ? 2 : 4;
  let offset = align(16 + headerLength);
  const levels = header.levels.map((level, index) => {
    const values = header.planes * level.width * level.height * 4;
    if (offset + values * valueBytes + 8 > bytes.length) fail(`is truncated in level ${index}`);
    // A view, not a copy: every level starts at a multiple of 16 bytes, as a typed array needs.
    const planes = half ? new Uint16Array(buffer, offset, values) : new Float32Array(buffer, offset, values);
    offset = align(offset + values * valueBytes);
    return { width: level.width, height: level.height, rms: level.rms, planes };
  });
  if (offset + 8 !== bytes.length) fail(`has ${bytes.length - offset - 8} bytes more than its header describes`);
  return { header, half, levels };
}
