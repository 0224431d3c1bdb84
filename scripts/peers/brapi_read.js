// Reads a study's observation units and observations from a BrAPI v2 server through BrAPI.js
// (@solgenomics/brapijs), as a breeding database's client would, and prints them as JSON:
// {"units": [...observationUnitDbId], "observations": [[unit, variable, value], ...]}.
//   NODE_PATH=target/brapi-client/node_modules node brapi_read.js BASE_URL STUDY PAGE_SIZE
const BrAPI = require("@solgenomics/brapijs");

const [base, study, pageSize] = process.argv.slice(2);
const client = BrAPI(base, "v2.1", null);
const out = { units: [], observations: [] };
client
  .observationunits({ studyDbId: study, pageSize: Number(pageSize) })
  .all((units) => {
    out.units = units.map((u) => u.observationUnitDbId);
    client
      .observations({ studyDbId: study, pageSize: Number(pageSize) })
      .all((obs) => {
        out.observations = obs.map((o) => [
          o.observationUnitDbId,
          o.observationVariableDbId,
          o.value,
        ]);
        process.stdout.write(JSON.stringify(out));
      });
  });
