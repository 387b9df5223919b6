// The live-view test's client (tests/ros/test_ros_foxglove.py): connects to a Foxglove
// WebSocket server with @foxglove/ws-protocol, lists the advertised channels, subscribes to
// every one and writes, as JSON, the channels and the first N messages of each (base64); it
// ends when each of the WAIT_FOR topics (comma-separated) has N, or at the timeout.
// foxglove-sdk 0.30 sends an advertisement before it enters the channel in the client's table,
// so a client that answers at once can be told "Unknown channel ID: K"; like an app that
// retries, this client subscribes to K again (a second refusal of the same channel is an error).
//   node fox_client.mjs URL SUBPROTOCOL N TIMEOUT_MS OUT.json WAIT_FOR
import { writeFileSync } from "node:fs";
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const [url, subprotocol, nArg, timeoutArg, out, waitArg] = process.argv.slice(2);
const waitFor = waitArg.split(",");
const want = Number(nArg);
const channels = new Map(); // channel id -> channel
const bySub = new Map(); // subscription id -> topic
const messages = {}; // topic -> [base64] of its first min(N, KEEP) messages
const counts = {}; // topic -> messages received
const KEEP = 100;
let done = false;

function finish(code, error) {
  if (done) return;
  done = true;
  const doc = { channels: [...channels.values()], messages, counts, retried: [...retried], error: error ?? null };
  writeFileSync(out, JSON.stringify(doc));
  try { client.close(); } catch { /* closing */ }
  process.exit(code);
}

const ws = new WebSocket(url, [subprotocol]);
ws.binaryType = "arraybuffer";
const client = new FoxgloveClient({ ws });
client.on("open", () => console.log("open"));
client.on("error", (e) => finish(2, String(e && e.message ? e.message : e)));
client.on("close", () => finish(3, "closed by the server"));
const retried = new Set(); // channel ids subscribed to again after "Unknown channel ID"
client.on("status", ({ message }) => {
  const m = /^Unknown channel ID: (\d+)$/.exec(message);
  if (!m) return;
  const id = Number(m[1]);
  const ch = channels.get(id);
  if (!ch || retried.has(id)) return finish(5, `subscription refused: ${message}`);
  retried.add(id);
  for (const [sub, topic] of bySub) if (topic === ch.topic) bySub.delete(sub);
  setTimeout(() => bySub.set(client.subscribe(id), ch.topic), 50);
});
process.on("SIGTERM", () => finish(0));
client.on("advertise", (list) => {
  for (const ch of list) {
    if (channels.has(ch.id)) continue;
    channels.set(ch.id, ch);
    messages[ch.topic] = [];
    counts[ch.topic] = 0;
    bySub.set(client.subscribe(ch.id), ch.topic);
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const topic = bySub.get(subscriptionId);
  const got = messages[topic];
  counts[topic] += 1;
  if (got.length < Math.min(want, KEEP)) {
    got.push(Buffer.from(data.buffer, data.byteOffset, data.byteLength).toString("base64"));
  }
  if (waitFor.every((t) => (counts[t] ?? 0) >= want)) finish(0);
});
setTimeout(() => finish(channels.size ? 0 : 4, channels.size ? null : "no channel advertised"), Number(timeoutArg));
