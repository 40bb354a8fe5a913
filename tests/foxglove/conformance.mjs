// The live view judged by Foxglove's own code. Connects to formation-live with the
// official client (@foxglove/ws-protocol over the `ws` package), subscribes to every
// channel it advertises and, for the given number of seconds, validates every message:
//   - channels with a Foxglove schema (schemaName "foxglove.X") against the official JSON
//     schema of @foxglove/schemas (and the advertised schema must be that schema);
//   - the view's own channels against the JSON schema they advertise.
// Prints one JSON line {"serverInfo":…, "channels":{topic:{schemaName, messages}},
// "invalid":N, "errors":[first few]} and exits 1 if any message is invalid, a channel sent
// nothing, or the connection failed; 2 on bad arguments.
//   node tests/foxglove/conformance.mjs --port 8765 --seconds 30
import FoxgloveClientModule from "@foxglove/ws-protocol";
import schemasModule from "@foxglove/schemas/jsonschema.js";
import AjvModule from "ajv";
import WebSocket from "ws";
import { isDeepStrictEqual } from "node:util";

const FoxgloveClient = FoxgloveClientModule.FoxgloveClient ?? FoxgloveClientModule.default ?? FoxgloveClientModule;
const Ajv = AjvModule.default ?? AjvModule;
const schemas = schemasModule.default ?? schemasModule;

function usage(msg) {
  console.error(`error: ${msg}; usage: node conformance.mjs --port P [--host H] [--seconds S]`);
  process.exit(2);
}
const args = process.argv.slice(2);
const opt = { host: "127.0.0.1", port: null, seconds: 30 };
for (let i = 0; i < args.length; i += 2) {
  const [k, v] = [args[i], args[i + 1]];
  if (v === undefined) usage(`${k} needs a value`);
  if (k === "--port") opt.port = Number(v);
  else if (k === "--host") opt.host = v;
  else if (k === "--seconds") opt.seconds = Number(v);
  else usage(`unknown argument ${k}`);
}
if (!Number.isInteger(opt.port) || opt.port < 1 || opt.port > 65535) usage("--port must be 1–65535");
if (!(opt.seconds > 0 && opt.seconds <= 3600)) usage("--seconds must be in (0, 3600]");

const ajv = new Ajv({ allErrors: true, strict: false });
const channels = new Map(); // channel id → { topic, schemaName, validate, messages }
const bySubscription = new Map();
const errors = [];
let invalid = 0;
let serverInfo = null;
let failure = null;

function fail(msg) {
  if (errors.length < 10) errors.push(msg);
  invalid += 1;
}

const ws = new WebSocket(`ws://${opt.host}:${opt.port}/`, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
client.on("error", (e) => { failure = `client error: ${e?.message ?? e}`; });
client.on("close", (e) => { if (!done) failure = failure ?? `server closed the connection (code ${e?.code})`; });
client.on("serverInfo", (info) => { serverInfo = { name: info.name, capabilities: info.capabilities }; });
client.on("advertise", (list) => {
  for (const c of list) {
    let schema;
    if (c.schemaEncoding !== "jsonschema" || c.encoding !== "json") {
      fail(`${c.topic}: encoding ${c.encoding}/${c.schemaEncoding}, this test knows json/jsonschema only`);
      continue;
    }
    try {
      schema = JSON.parse(c.schema);
    } catch (e) {
      fail(`${c.topic}: advertised schema is not JSON: ${e.message}`);
      continue;
    }
    if (c.schemaName.startsWith("foxglove.")) {
      const official = schemas[c.schemaName.slice("foxglove.".length)];
      if (!official) {
        fail(`${c.topic}: ${c.schemaName} is not a schema of @foxglove/schemas`);
        continue;
      }
      if (!isDeepStrictEqual(schema, official)) fail(`${c.topic}: the advertised ${c.schemaName} schema differs from @foxglove/schemas'`);
      schema = official;
    }
    const validate = ajv.compile(schema);
    channels.set(c.id, { topic: c.topic, schemaName: c.schemaName, validate, messages: 0 });
    bySubscription.set(client.subscribe(c.id), c.id);
  }
});
const decoder = new TextDecoder("utf-8", { fatal: true });
client.on("message", ({ subscriptionId, data }) => {
  const ch = channels.get(bySubscription.get(subscriptionId));
  if (!ch) return fail(`a message for subscription ${subscriptionId}, which was never made`);
  ch.messages += 1;
  let value;
  try {
    value = JSON.parse(decoder.decode(new Uint8Array(data.buffer, data.byteOffset, data.byteLength)));
  } catch (e) {
    return fail(`${ch.topic} message ${ch.messages}: not UTF-8 JSON: ${e.message}`);
  }
  if (!ch.validate(value)) {
    const first = ch.validate.errors.slice(0, 3).map((e) => `${e.instancePath || "/"} ${e.message}`).join("; ");
    fail(`${ch.topic} message ${ch.messages} fails ${ch.schemaName}: ${first}`);
  }
});

let done = false;
setTimeout(() => {
  done = true;
  client.close();
  const summary = {};
  for (const c of channels.values()) summary[c.topic] = { schemaName: c.schemaName, messages: c.messages };
  const silent = [...channels.values()].filter((c) => c.messages === 0).map((c) => c.topic);
  if (!serverInfo) failure = failure ?? "no serverInfo received";
  if (channels.size === 0) failure = failure ?? "no channel advertised";
  if (silent.length) failure = failure ?? `no message on ${silent.join(", ")}`;
  console.log(JSON.stringify({ serverInfo, channels: summary, invalid, errors, failure }));
  process.exit(invalid === 0 && !failure ? 0 : 1);
}, opt.seconds * 1000);
