#!/usr/bin/env node
// Validates a .gltf or .glb with Khronos' glTF-Validator (npm package gltf-validator).
//   node gltf_validate.js VALIDATOR_DIR FILE
// Prints the report's summary as one JSON line; exits 0 when it has no errors, 1 when it has,
// 2 when the file or the validator cannot be read.
'use strict';
const fs = require('fs');
const path = require('path');
if (process.argv.length !== 4) {
  console.error('usage: gltf_validate.js VALIDATOR_DIR FILE');
  process.exit(2);
}
let validator;
try {
  validator = require(path.resolve(process.argv[2]));
} catch (e) {
  console.error('cannot load gltf-validator from ' + process.argv[2] + ': ' + e.message);
  process.exit(2);
}
const file = process.argv[3];
let data;
try {
  data = new Uint8Array(fs.readFileSync(file));
} catch (e) {
  console.error('cannot read ' + file + ': ' + e.message);
  process.exit(2);
}
const dir = path.dirname(file);
validator
  .validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 100,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.join(dir, decodeURIComponent(uri)), (err, buf) => (err ? reject(err.toString()) : resolve(new Uint8Array(buf))));
      }),
  })
  .then((report) => {
    const i = report.issues;
    const errors = i.messages.filter((m) => m.severity === 0).map((m) => m.code + ' ' + m.pointer + ': ' + m.message);
    console.log(JSON.stringify({validator: report.validatorVersion, errors: i.numErrors, warnings: i.numWarnings, infos: i.numInfos, first_errors: errors.slice(0, 5)}));
    process.exit(i.numErrors === 0 ? 0 : 1);
  })
  .catch((e) => {
    console.error('gltf-validator failed on ' + file + ': ' + e);
    process.exit(2);
  });
