// A third-party viewer for the live-view tests: Foxglove's own npm client
// (@foxglove/ws-protocol, over the `ws` package) connects to ws://ADDR, subscribes to every
// channel it is advertised, counts the messages it receives per topic and prints, when the
// server closes the connection (or after TIMEOUT_S), one JSON line:
// {"subprotocol", "server", "channels", "received": {topic: count}, "close": {code, reason},
//  "errors": [...]}.
// Usage: node foxglove_ws_client.js ADDR [TIMEOUT_S] [SUBPROTOCOL,...]
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const [addr, timeoutArg, protocolsArg] = process.argv.slice(2);
const timeoutS = Number(timeoutArg || 120);
const protocols = (protocolsArg || FoxgloveClient.SUPPORTED_SUBPROTOCOL).split(",");
const ws = new WebSocket(`ws://${addr}`, protocols);
const client = new FoxgloveClient({ ws });
const out = { subprotocol: null, server: null, channels: 0, received: {}, close: null, errors: [] };
const topics = new Map(); // subscription id -> topic

function finish() {
  process.stdout.write(JSON.stringify(out) + "\n");
  process.exit(0);
}

client.on("open", () => { out.subprotocol = ws.protocol; });
client.on("serverInfo", (info) => { out.server = info.name; });
client.on("advertise", (channels) => {
  for (const ch of channels) {
    out.channels += 1;
    topics.set(client.subscribe(ch.id), ch.topic);
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const topic = topics.get(subscriptionId) || `?${subscriptionId}`;
  out.received[topic] = (out.received[topic] || 0) + 1;
  if (!(data instanceof DataView)) out.errors.push(`message data is not a DataView on ${topic}`);
});
client.on("error", (e) => { out.errors.push(String(e && e.message ? e.message : e)); });
client.on("close", (ev) => {
  out.close = { code: ev.code, reason: String(ev.reason || "") };
  finish();
});
setTimeout(() => { out.errors.push(`no close within ${timeoutS} s`); finish(); }, timeoutS * 1000);
