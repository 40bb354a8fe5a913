// A companion MCAP (formation-bag foxglove) judged by Foxglove's own code: read with the
// official reader (@mcap/core) and every message validated against its schema with ajv —
// foxglove.* schemas against @foxglove/schemas' official JSON schema (the schema stored in
// the file must equal it), the view's own schemas against the one stored in the file.
// Prints one JSON line {"channels":{topic:{schemaName, messages}}, "invalid":N,
// "errors":[…], "failure":…} and exits 1 on any invalid message or unreadable file.
//   node tests/foxglove/validate-mcap.mjs FILE.mcap
import { McapStreamReader } from "@mcap/core";
import schemasModule from "@foxglove/schemas/jsonschema.js";
import AjvModule from "ajv";
import { readFileSync } from "node:fs";
import { isDeepStrictEqual } from "node:util";

const Ajv = AjvModule.default ?? AjvModule;
const schemas = schemasModule.default ?? schemasModule;
const file = process.argv[2];
if (!file || process.argv.length > 3) {
  console.error("error: give one MCAP file; usage: node validate-mcap.mjs FILE.mcap");
  process.exit(2);
}

const ajv = new Ajv({ allErrors: true, strict: false });
const text = new TextDecoder("utf-8", { fatal: true });
const schemaById = new Map(), channelById = new Map();
const errors = [];
let invalid = 0, failure = null;
const fail = (msg) => { if (errors.length < 10) errors.push(msg); invalid += 1; };

try {
  const reader = new McapStreamReader({ validateCrcs: true });
  reader.append(readFileSync(file));
  for (let rec; (rec = reader.nextRecord()); ) {
    // The summary section repeats the Schema and Channel records: keep the first.
    if (rec.type === "Schema" && schemaById.has(rec.id)) continue;
    if (rec.type === "Channel" && channelById.has(rec.id)) continue;
    if (rec.type === "Schema") {
      let schema = JSON.parse(text.decode(rec.data));
      if (rec.encoding !== "jsonschema") fail(`schema ${rec.name}: encoding ${rec.encoding}, not jsonschema`);
      if (rec.name.startsWith("foxglove.")) {
        const official = schemas[rec.name.slice("foxglove.".length)];
        if (!official) fail(`schema ${rec.name} is not one of @foxglove/schemas`);
        else if (!isDeepStrictEqual(schema, official)) fail(`schema ${rec.name} differs from @foxglove/schemas'`);
        schema = official ?? schema;
      }
      schemaById.set(rec.id, { name: rec.name, validate: ajv.compile(schema) });
    } else if (rec.type === "Channel") {
      const schema = schemaById.get(rec.schemaId);
      if (!schema) { fail(`channel ${rec.topic}: schema ${rec.schemaId} not written before it`); continue; }
      if (rec.messageEncoding !== "json") fail(`channel ${rec.topic}: message encoding ${rec.messageEncoding}`);
      channelById.set(rec.id, { topic: rec.topic, schema, messages: 0 });
    } else if (rec.type === "Message") {
      const ch = channelById.get(rec.channelId);
      if (!ch) { fail(`a message on channel ${rec.channelId}, which was never written`); continue; }
      ch.messages += 1;
      const value = JSON.parse(text.decode(rec.data));
      if (!ch.schema.validate(value)) {
        const first = ch.schema.validate.errors.slice(0, 3).map((e) => `${e.instancePath || "/"} ${e.message}`).join("; ");
        fail(`${ch.topic} message ${ch.messages} fails ${ch.schema.name}: ${first}`);
      }
    }
  }
  if (!reader.done()) failure = "the file ends inside a record";
} catch (e) {
  failure = `unreadable: ${e.message}`;
}
const summary = {};
for (const c of channelById.values()) summary[c.topic] = { schemaName: c.schema.name, messages: c.messages };
console.log(JSON.stringify({ channels: summary, invalid, errors, failure }));
process.exit(invalid === 0 && !failure ? 0 : 1);
