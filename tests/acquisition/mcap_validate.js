// Validate an MCAP file with the official TypeScript implementation (@mcap/core):
// indexed (seeking) read and streaming read with CRC checks; prints message counts as JSON.
// Usage: NODE_PATH=DIR/node_modules node mcap_validate.js FILE.mcap
const fs = require("fs");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const fzstd = require("fzstd");

const decompressHandlers = { zstd: (buf, size) => fzstd.decompress(buf, new Uint8Array(Number(size))) };

async function indexed(path) {
  const fd = fs.openSync(path, "r");
  const size = fs.fstatSync(fd).size;
  const readable = {
    size: async () => BigInt(size),
    read: async (offset, length) => {
      const buf = Buffer.alloc(Number(length));
      fs.readSync(fd, buf, 0, Number(length), Number(offset));
      return new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
    },
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  const counts = {};
  for await (const msg of reader.readMessages()) {
    const topic = reader.channelsById.get(msg.channelId).topic;
    counts[topic] = (counts[topic] || 0) + 1;
  }
  const meta = [];
  for await (const m of reader.readMetadata()) meta.push(m.name);
  const att = [];
  for await (const a of reader.readAttachments()) att.push(a.name);
  return { counts, metadata: meta, attachments: att };
}

function streamed(path) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(new Uint8Array(fs.readFileSync(path)));
  const channels = new Map();
  const counts = {};
  let rec;
  while ((rec = reader.nextRecord())) {
    if (rec.type === "Channel") channels.set(rec.id, rec.topic);
    if (rec.type === "Message") {
      const topic = channels.get(rec.channelId);
      counts[topic] = (counts[topic] || 0) + 1;
    }
  }
  return { counts, done: reader.done() };
}

(async () => {
  const path = process.argv[2];
  const out = { indexed: await indexed(path), streamed: streamed(path) };
  process.stdout.write(JSON.stringify(out) + "\n");
})().catch((e) => { process.stderr.write(String(e && e.stack || e) + "\n"); process.exit(1); });
