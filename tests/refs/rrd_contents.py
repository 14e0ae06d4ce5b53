"""What a rerun recording holds, read back with the official rerun SDK (rerun-sdk 0.36.3):
how many blueprints it carries, every entity with its chunk and row counts, whether it is
static and its components, and, for the entities named after the file, every column's values.

    python tests/refs/rrd_contents.py RUN.rrd /plots/outcome_over_tray ...

Prints one JSON object: {"blueprints": n, "entities": {path: {"chunks", "rows", "static",
"components"}}, "data": {path: {column: [values...]}}}.
"""

import json
import sys

from rerun.experimental import RrdReader


def main() -> None:
    path, wanted = sys.argv[1], set(sys.argv[2:])
    reader = RrdReader(path)
    out = {"blueprints": len(reader.blueprints()), "entities": {}, "data": {}}
    for chunk in reader.stream():
        entity = chunk.entity_path
        info = out["entities"].setdefault(
            entity, {"chunks": 0, "rows": 0, "static": False, "components": []}
        )
        info["chunks"] += 1
        info["rows"] += chunk.num_rows
        info["static"] = info["static"] or chunk.is_static
        batch = chunk.to_record_batch()
        names = {n for n in batch.schema.names if ":" in n}
        info["components"] = sorted(set(info["components"]) | names)
        if entity in wanted:
            columns = out["data"].setdefault(entity, {})
            for name, column in zip(batch.schema.names, batch.columns):
                columns.setdefault(name, []).extend(column.to_pylist())
    json.dump(out, sys.stdout, default=str)


if __name__ == "__main__":
    main()
