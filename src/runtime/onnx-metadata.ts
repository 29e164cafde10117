/**
 * The `metadata_props` of an ONNX model file (ModelProto field 14: repeated key/value string
 * pairs), read straight from the protobuf bytes. onnxruntime-web does not expose custom model
 * metadata, and a protobuf library plus the ONNX schema would be a large dependency for one
 * repeated string field, so this walks the top level of the message: varint tags, skipping every
 * other field by its wire type.
 */

function varint(b: Uint8Array, at: { i: number }): number {
  let result = 0;
  let shift = 1;
  for (;;) {
    if (at.i >= b.length) throw new Error('truncated varint');
    const byte = b[at.i++]!;
    result += (byte & 0x7f) * shift;
    if (byte < 0x80) return result;
    shift *= 128;
    if (shift > 2 ** 63) throw new Error('varint too long');
  }
}

function skip(b: Uint8Array, wire: number, at: { i: number }): void {
  if (wire === 0) varint(b, at);
  else if (wire === 1) at.i += 8;
  else if (wire === 2) {
    const n = varint(b, at); // read first: `at.i += varint(b, at)` would add to the old index
    at.i += n;
  }
  else if (wire === 5) at.i += 4;
  else throw new Error(`unsupported wire type ${wire}`);
  if (at.i > b.length) throw new Error('truncated field');
}

const utf8 = new TextDecoder();

function entry(b: Uint8Array): [string, string] {
  const at = { i: 0 };
  let key = '';
  let value = '';
  while (at.i < b.length) {
    const tag = varint(b, at);
    const field = Math.floor(tag / 8);
    const wire = tag % 8;
    if (wire === 2 && (field === 1 || field === 2)) {
      const n = varint(b, at);
      const s = utf8.decode(b.subarray(at.i, at.i + n));
      at.i += n;
      if (field === 1) key = s;
      else value = s;
    } else skip(b, wire, at);
  }
  return [key, value];
}

/** Key/value metadata of an ONNX model; throws on bytes that are not a protobuf message. */
export function onnxMetadata(bytes: Uint8Array): Record<string, string> {
  const out: Record<string, string> = {};
  const at = { i: 0 };
  while (at.i < bytes.length) {
    const tag = varint(bytes, at);
    const field = Math.floor(tag / 8);
    const wire = tag % 8;
    if (field === 0) throw new Error('field number 0');
    if (field === 14 && wire === 2) {
      const n = varint(bytes, at);
      if (at.i + n > bytes.length) throw new Error('truncated metadata entry');
      const [k, v] = entry(bytes.subarray(at.i, at.i + n));
      out[k] = v;
      at.i += n;
    } else skip(bytes, wire, at);
  }
  return out;
}
