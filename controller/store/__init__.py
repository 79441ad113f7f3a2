"""The results store (controller/store/results.py): SQLite or PostgreSQL behind one interface.

``ResultsStore(target)`` / ``open_store(target)``: ``target`` a path or ``sqlite:///PATH``
(SQLite), or ``postgresql://...`` (PostgreSQL; several cells share one database).
"""
from controller.store.records import MeasurementRecord, StoreError, StoreOpenError, write_pnm
from controller.store.results import ALL_CELLS, IMAGE_POLICIES, ResultsStore, open_store, rows_for_part_id
from controller.store.schema import SCHEMA_VERSION

__all__ = ["ALL_CELLS", "IMAGE_POLICIES", "MeasurementRecord", "ResultsStore", "SCHEMA_VERSION", "StoreError",
           "StoreOpenError", "open_store", "rows_for_part_id", "write_pnm"]
