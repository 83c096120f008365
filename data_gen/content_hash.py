"""A content hash of a DatasetDict: equal exactly when every split holds the same rows in the same order."""

from __future__ import annotations

import hashlib

import pyarrow as pa


def dataset_content_hash(dataset_dict) -> str:
    digest = hashlib.sha256()
    for split in sorted(dataset_dict):
        table = dataset_dict[split].with_format("arrow")[:]
        # One chunk per column and no schema metadata, so only the contents count.
        columns = [table.column(name).combine_chunks() for name in table.column_names]
        table = pa.Table.from_arrays(columns, names=table.column_names)
        sink = pa.BufferOutputStream()
        with pa.ipc.new_stream(sink, table.schema) as writer:
            writer.write_table(table)
        digest.update(split.encode())
        digest.update(hashlib.sha256(sink.getvalue()).digest())
    return digest.hexdigest()
