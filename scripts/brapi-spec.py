#!/usr/bin/env python3
"""Builds the BrAPI v2 subset that phyllo's dashboard serves, as one OpenAPI 3.0 JSON document,
from a checkout of the BrAPI project's specification (github.com/plantbreeding/BrAPI, MIT
licence).

The specification is published as YAML fragments (one per endpoint group and schema), each a
small OpenAPI document; the project joins them by merging their `paths` and `components`. This
script does the same for the Core and Phenotyping modules and the shared components, keeps the
GET operations of the endpoints phyllo serves, and drops the components they do not reach. The
result is committed as test data (crates/phyllo-cli/tests/data/brapi/), because CI cannot reach
GitHub; the test validates every BrAPI response of the dashboard against it.

    python3 scripts/brapi-spec.py /path/to/BrAPI crates/phyllo-cli/tests/data/brapi/brapi-v2-subset.json
"""

import glob
import json
import os
import subprocess
import sys

import yaml

# The endpoints phyllo serves (GET only).
PATHS = [
    "/serverinfo",
    "/studies",
    "/studies/{studyDbId}",
    "/observationunits",
    "/observationunits/{observationUnitDbId}",
    "/variables",
    "/variables/{observationVariableDbId}",
    "/observations",
    "/observations/{observationDbId}",
]
MODULES = ["BrAPI-Core", "BrAPI-Phenotyping", "Components"]


def merged(root):
    paths, components = {}, {}
    for module in MODULES:
        pattern = os.path.join(root, "Specification", module, "**", "*.yaml")
        for name in sorted(glob.glob(pattern, recursive=True)):
            with open(name, encoding="utf-8") as f:
                doc = yaml.safe_load(f)
            if not isinstance(doc, dict):
                continue
            paths.update(doc.get("paths") or {})
            for kind, entries in (doc.get("components") or {}).items():
                components.setdefault(kind, {}).update(entries or {})
    with open(os.path.join(root, "Specification", "BrAPI-Core", "swaggerMetaData.yaml"), encoding="utf-8") as f:
        meta = yaml.safe_load(f)
    return meta, paths, components


def refs(node, out):
    if isinstance(node, dict):
        for k, v in node.items():
            if k == "$ref" and isinstance(v, str) and v.startswith("#/components/"):
                out.add(tuple(v[len("#/components/"):].split("/", 1)))
            else:
                refs(v, out)
    elif isinstance(node, list):
        for v in node:
            refs(v, out)


def main():
    root, out_path = sys.argv[1], sys.argv[2]
    meta, paths, components = merged(root)
    kept = {}
    for p in PATHS:
        if p not in paths or "get" not in paths[p]:
            sys.exit(f"{p}: no GET operation in the specification")
        entry = {"get": paths[p]["get"]}
        if "parameters" in paths[p]:
            entry["parameters"] = paths[p]["parameters"]
        kept[p] = entry
    # The components reachable from the kept operations.
    reached, todo = set(), set()
    refs(kept, todo)
    while todo:
        key = todo.pop()
        if key in reached:
            continue
        reached.add(key)
        kind, name = key
        if name not in components.get(kind, {}):
            sys.exit(f"unresolved reference #/components/{kind}/{name}")
        refs(components[kind][name], todo)
    comps = {}
    for kind, name in sorted(reached):
        comps.setdefault(kind, {})[name] = components[kind][name]
    comps["securitySchemes"] = meta.get("components", {}).get("securitySchemes", {})
    commit = subprocess.run(
        ["git", "-C", root, "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    doc = {
        "openapi": "3.0.0",
        "info": {
            "title": "BrAPI v2 (Core and Phenotyping), the GET endpoints phyllo serves",
            "version": "2.1",
            "description": "Joined from the YAML fragments of github.com/plantbreeding/BrAPI "
            f"(commit {commit or 'unknown'}, MIT licence, see LICENSE beside this file) by "
            "phyllo's scripts/brapi-spec.py.",
        },
        "servers": [{"url": "/brapi/v2"}],
        "paths": kept,
        "components": comps,
    }
    with open(out_path, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1, sort_keys=True)
        f.write("\n")
    print(f"{out_path}: {len(kept)} paths, {len(reached)} components, commit {commit}")


if __name__ == "__main__":
    main()
