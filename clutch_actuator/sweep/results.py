# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The results of a sweep: one row per case, written as cases finish; resume.

``--out DIR`` holds

* ``cases.parquet/``: a Parquet dataset (pyarrow), one ``part-NNNNNN.parquet``
  per flushed batch; read it whole with :func:`read_results`
  (``pyarrow.parquet.read_table('DIR/cases.parquet')`` reads it too);
* ``cases.csv``: the same rows, appended at every flush;
* ``sweep.yaml``: the design (names, every case), the base params file and its
  SHA-256, the scenarios, the seed, the engine and the versions.

A batch is flushed every ``flush_rows`` rows or ``flush_seconds`` seconds,
whichever comes first, and at the end, so a killed sweep loses at most the
unflushed batch. Rerunning the same command with the same ``--out`` reads the
case ids of the Parquet dataset and runs only the others; the CSV is rewritten
from the dataset first, so the two agree again after a kill between them.
"""

import csv
from datetime import datetime, timezone
import hashlib
import json
import os
from pathlib import Path
import shutil
import time

import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from .case import FLOAT_METRICS

DATASET = 'cases.parquet'
CSV = 'cases.csv'
MANIFEST = 'sweep.yaml'
LOCK = '.sweep.lock'

#: Rows per flushed batch at most, and the age of its oldest row at most [s].
FLUSH_ROWS = 200
FLUSH_SECONDS = 5.0

_ARROW = {'float': pa.float64(), 'int': pa.int64(), 'bool': pa.bool_(), 'str': pa.string(),
          'list': pa.string()}


def columns(inputs):
    """
    Return the schema of the results table.

    :param inputs: list of (input column name, ParamInfo kind), in design order
    :return: pyarrow.Schema: case_id, scenario, the inputs, status, reason, the KPIs,
        final_state, self_locked, diverged, samples, sim_wall_time_s, wall_time_s,
        cpu_time_s, attempts, worker
    """
    fields = [pa.field('case_id', pa.string()), pa.field('scenario', pa.string())]
    fields += [pa.field(name, _ARROW.get(kind, pa.string())) for name, kind in inputs]
    fields += [pa.field('status', pa.string()), pa.field('reason', pa.string())]
    fields += [pa.field(name, pa.float64()) for name in FLOAT_METRICS]
    fields += [pa.field('final_state', pa.string()), pa.field('self_locked', pa.bool_()),
               pa.field('diverged', pa.bool_()), pa.field('samples', pa.int64()),
               pa.field('sim_wall_time_s', pa.float64()), pa.field('wall_time_s', pa.float64()),
               pa.field('cpu_time_s', pa.float64()), pa.field('attempts', pa.int64()),
               pa.field('worker', pa.string())]
    return pa.schema(fields)


def _cell(value, dtype):
    """Return a value as its column stores it (lists as JSON text)."""
    if value is None:
        return None
    if pa.types.is_string(dtype) and not isinstance(value, str):
        return json.dumps(value)
    return value


def read_results(out):
    """
    Read the results of a sweep as one pyarrow Table, one row per case id.

    A case id written twice (a kill during the final compaction) keeps its first row.

    :param out: the ``--out`` directory
    :return: pyarrow.Table, or None if nothing was written yet
    """
    parts = sorted((Path(out) / DATASET).glob('part-*.parquet'))
    if not parts:
        return None
    seen, tables = set(), []
    for part in parts:
        table = pq.read_table(part)
        ids = table.column('case_id').to_pylist()
        keep = [case_id not in seen for case_id in ids]
        seen.update(ids)
        tables.append(table.filter(pa.array(keep)) if not all(keep) else table)
    return pa.concat_tables(tables, promote_options='default')


def finished_ids(out):
    """Return the set of case ids already in the Parquet dataset of ``out``."""
    table = read_results(out)
    return set() if table is None else set(table.column('case_id').to_pylist())


class ResultWriter:
    """Append result rows to the Parquet dataset and the CSV of one ``--out`` directory."""

    def __init__(self, out, schema, flush_rows=None, flush_seconds=None, clock=time.monotonic):
        """
        Open the writer; the CSV is rewritten from the dataset (resume).

        :param out: the ``--out`` directory (created)
        :param schema: the table schema (see :func:`columns`)
        :param flush_rows: rows per batch at most (default: FLUSH_ROWS)
        :param flush_seconds: age of the oldest unflushed row at most (default: FLUSH_SECONDS)
        :param clock: monotonic time source (tests)
        """
        self.out = Path(out)
        self.schema = schema
        self.flush_rows = FLUSH_ROWS if flush_rows is None else flush_rows
        self.flush_seconds = FLUSH_SECONDS if flush_seconds is None else flush_seconds
        self.clock = clock
        self.dataset = self.out / DATASET
        self.dataset.mkdir(parents=True, exist_ok=True)
        self.batch = []
        self.batch_started = None
        self.written = 0
        parts = sorted(self.dataset.glob('part-*.parquet'))
        self.next_part = 1 + max((int(p.stem.split('-')[1]) for p in parts), default=-1)
        self._rewrite_csv()

    def _rewrite_csv(self):
        """Write cases.csv anew from the dataset (the header alone when it is empty)."""
        table = read_results(self.out)
        tmp = self.out / (CSV + '.tmp')
        with tmp.open('w', newline='') as stream:
            writer = csv.writer(stream)
            writer.writerow(self.schema.names)
            if table is not None:
                for row in table.to_pylist():
                    writer.writerow(self._csv_row(row))
        tmp.replace(self.out / CSV)

    def _csv_row(self, row):
        return ['' if row.get(name) is None else row.get(name) for name in self.schema.names]

    def add(self, row):
        """Add one result row; flush when the batch is full or old enough."""
        if not self.batch:
            self.batch_started = self.clock()
        self.batch.append(row)
        if len(self.batch) >= self.flush_rows:
            self.flush()

    def tick(self):
        """Flush the batch if its oldest row waited ``flush_seconds``."""
        if self.batch and self.clock() - self.batch_started >= self.flush_seconds:
            self.flush()

    def flush(self):
        """Write the batch as one Parquet part file and append it to the CSV."""
        if not self.batch:
            return
        arrays = {field.name: [_cell(row.get(field.name), field.type) for row in self.batch]
                  for field in self.schema}
        table = pa.table(arrays, schema=self.schema)
        name = f'part-{self.next_part:06d}.parquet'
        tmp = self.dataset / (name + '.tmp')
        pq.write_table(table, tmp)
        tmp.replace(self.dataset / name)
        self.next_part += 1
        with (self.out / CSV).open('a', newline='') as stream:
            writer = csv.writer(stream)
            for row in table.to_pylist():
                writer.writerow(self._csv_row(row))
        self.written += len(self.batch)
        self.batch = []

    def compact(self):
        """Merge the part files into one, rows sorted by case id, and rewrite the CSV so."""
        self.flush()
        parts = sorted(self.dataset.glob('part-*.parquet'))
        if not parts:
            return
        table = read_results(self.out).sort_by('case_id')
        name = f'part-{self.next_part:06d}.parquet'
        tmp = self.dataset / (name + '.tmp')
        pq.write_table(table, tmp)
        # The merged file sorts after the parts until they are gone: a kill in between
        # leaves duplicates, and read_results keeps the first row of each case id.
        tmp.replace(self.dataset / name)
        for part in parts:
            part.unlink()
        (self.dataset / name).rename(self.dataset / 'part-000000.parquet')
        self.next_part = 1
        self._rewrite_csv()


def file_sha256(path):
    """Return the SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def design_fingerprint(cases, params_sha256):
    """Return the SHA-256 that identifies a sweep: every case (id, scenario, overrides)."""
    text = json.dumps({'cases': [[c['case_id'], c['scenario'], c['overrides']] for c in cases],
                       'params': params_sha256}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def versions():
    """Return the versions of what computed the results."""
    from importlib.metadata import PackageNotFoundError, version
    import platform
    out = {'python': platform.python_version()}
    for dist in ('clutch_actuator', 'numpy', 'scipy', 'numba', 'pyarrow', 'dask', 'distributed'):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = None
    return out


def read_manifest(out):
    """Return the sweep.yaml of ``out`` as a dict, or None if there is none."""
    path = Path(out) / MANIFEST
    if not path.exists():
        return None
    return yaml.safe_load(path.read_text()) or {}


def write_manifest(out, manifest):
    """Write sweep.yaml (atomically), with the time it was written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    manifest = dict(manifest, written=datetime.now(timezone.utc).isoformat(timespec='seconds'))
    tmp = out / (MANIFEST + '.tmp')
    tmp.write_text(yaml.safe_dump(manifest, sort_keys=False, width=99))
    tmp.replace(out / MANIFEST)


class OutInUse(Exception):
    """Another sweep is writing into the same results directory."""


def lock_out(out):
    """
    Hold ``out`` for this sweep; return the open lock file (keep it open until the end).

    A POSIX record lock (``fcntl.lockf``) on ``out/.sweep.lock``: it belongs to this
    process alone (the pool's forked workers do not hold it) and ends with it, even
    when it is killed, so a crashed sweep never leaves ``out`` locked.

    :raises OutInUse: another sweep holds it (the message names its pid)
    """
    import fcntl
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    handle = open(out / LOCK, 'a+')
    try:
        fcntl.lockf(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.seek(0)
        holder = handle.read().strip() or 'unknown'
        handle.close()
        raise OutInUse(f'--out {out} is in use by another sweep (pid {holder}): wait for it, '
                       f'or choose another --out') from None
    handle.seek(0)
    handle.truncate()
    handle.write(f'{os.getpid()}\n')
    handle.flush()
    return handle


def clear(out):
    """Remove the results of an earlier sweep from ``out`` (``--force``)."""
    out = Path(out)
    shutil.rmtree(out / DATASET, ignore_errors=True)
    for name in (CSV, MANIFEST):
        (out / name).unlink(missing_ok=True)
