"""What a rerun recording holds, read back with the official rerun SDK (rerun-sdk 0.36.3):
every entity with its chunk and row counts and whether it is static, and, for the entities
named after the file, every column's values.

    python tests/refs/rrd_contents.py RUN.rrd /plots/outcome_over_tray ...

Prints one JSON object: {"entities": {path: {"chunks", "rows", "static"}}, "data": {path:
{column: [values...]}}}.
"""

import json
import sys

from rerun.experimental import RrdReader


def main() -> None:
    path, wanted = sys.argv[1], set(sys.argv[2:])
    out = {"entities": {}, "data": {}}
    for chunk in RrdReader(path).stream():
        entity = chunk.entity_path
        info = out["entities"].setdefault(entity, {"chunks": 0, "rows": 0, "static": False})
        info["chunks"] += 1
        info["rows"] += chunk.num_rows
        info["static"] = info["static"] or chunk.is_static
        if entity in wanted:
            batch = chunk.to_record_batch()
            columns = out["data"].setdefault(entity, {})
            for name, column in zip(batch.schema.names, batch.columns):
                columns.setdefault(name, []).extend(column.to_pylist())
    json.dump(out, sys.stdout, default=str)


if __name__ == "__main__":
    main()
