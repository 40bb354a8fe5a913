// Writes the official Foxglove JSON schemas the live view advertises into
// nodes/src/live/schemas/, verbatim from @foxglove/schemas (the version pinned in
// package.json). Rerun after bumping that version; conformance.mjs checks that what the
// server advertises still equals the package's schema.
//   node tests/foxglove/export-schemas.mjs
import { writeFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import schemas from "@foxglove/schemas/jsonschema.js";

const out = join(dirname(fileURLToPath(import.meta.url)), "../../nodes/src/live/schemas");
for (const name of ["SceneUpdate", "FrameTransforms"]) {
  writeFileSync(join(out, `foxglove.${name}.json`), JSON.stringify(schemas[name]) + "\n");
  console.log(`wrote foxglove.${name}.json`);
}
