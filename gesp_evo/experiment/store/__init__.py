"""One SQLite file per run (``run.db``): the record the analysis reads, and what ``resume`` uses.

The storage contract, what a reader may rely on:

- **One file, one run.** ``Store.create(out_dir, meta)`` makes ``out_dir/run.db``;
  ``Store.open(path)`` opens a file or a run directory, upgrading an older schema in place
  (missing tables created empty, a missing column added) and refusing a newer one in one line
  (``StoreError``). A store is a context manager: ``with Store.open(p) as store: ...``.
- **One transaction per generation.** ``write_generation`` writes a generation's evaluations,
  bodies, best changes, reference changes, re-evaluations and checkpoint atomically, so a
  reader (or a crash) sees whole generations only. Staged bodies and audits commit on their own
  (a finished body survives a kill mid-generation).
- **WAL, synchronous commits.** Readers never block the writer and read the last committed
  state; a process killed at any moment leaves a file that ``PRAGMA integrity_check`` finds
  clean and that holds every committed generation.
- **One writer.** The first write takes the writer claim; a second live writer is refused
  (``StoreBusyError``), a stale one stops at its next write (``StaleAttemptError``). Readers take
  no claim.
- **What resume reads.** ``last_checkpoint()`` (learner, stopper, counters and RNG state after
  the newest checkpointed generation), ``truncate_after(generation)`` drops what came after it,
  and a nested run's ``staged_bodies(generation)`` are the bodies it finished before the kill.
- **Typed, frozen records** (``records``): ``run_meta()`` gives a ``RunMeta``; ``evaluations()``
  the ``Evaluations`` columns; ``reevaluations()`` ``Reevaluation`` rows; a nested run's
  ``bodies()``, ``inner_evaluations()``, ``audits()``, ``inner_audits()``, ``risk_log()``
  and ``retrain()`` give ``Body``, ``InnerEvaluations``, ``Audit``, ``InnerAudit``,
  ``RiskSetting`` and ``Retrained``. Rows are in the order written. ``meta()``
  is the raw key/value table (JSON values), for entries the record does not name.

The package: ``schema`` (tables, version, migrations), ``codec`` (curves and JSON), ``records``,
``flat`` (``Store``: lifecycle, writer claim, meta, the generation write, the flat reads) and
``nested`` (the nested family's tables, a part of ``Store``).
"""

from gesp_evo.experiment.store.codec import unblob
from gesp_evo.experiment.store.flat import Store
from gesp_evo.experiment.store.records import (
    Audit,
    Body,
    Evaluations,
    InnerAudit,
    InnerEvaluations,
    Reevaluation,
    Retrained,
    RiskSetting,
    RunMeta,
)
from gesp_evo.experiment.store.schema import (
    AUDITS,
    DB_NAME,
    INNER_AUDITS,
    RISK_LOG,
    SCHEMA,
    SCHEMA_VERSION,
)

#: the audits table's DDL under its former name (``store_check`` imports it so)
_AUDITS = AUDITS

__all__ = [
    # the store
    "Store",
    "DB_NAME",
    # its records
    "Audit",
    "Body",
    "Evaluations",
    "InnerAudit",
    "InnerEvaluations",
    "Reevaluation",
    "Retrained",
    "RiskSetting",
    "RunMeta",
    # the schema
    "AUDITS",
    "INNER_AUDITS",
    "RISK_LOG",
    "SCHEMA",
    "SCHEMA_VERSION",
    "unblob",
]
