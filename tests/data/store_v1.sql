-- A results store written by the schema-version-1 store (controller/store.py before the PostgreSQL
-- backend), dumped with sqlite3's iterdump: two finished parts, one left in progress, a latched fault,
-- the lease's log. tests/unit/test_store_migrations.py migrates it.
BEGIN TRANSACTION;
CREATE TABLE lease (
    name TEXT PRIMARY KEY,
    token TEXT NOT NULL,
    host TEXT NOT NULL,
    local_key TEXT NOT NULL,
    pid INTEGER NOT NULL,
    pid_start TEXT,
    run_id TEXT NOT NULL,
    acquired_at REAL NOT NULL,
    renewed_at REAL NOT NULL,
    expires_at REAL NOT NULL
);
CREATE TABLE lease_log (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    at REAL NOT NULL,
    event TEXT NOT NULL CHECK (event IN ('acquired', 'released', 'refused', 'taken_over', 'lost')),
    run_id TEXT NOT NULL,
    host TEXT NOT NULL,
    pid INTEGER NOT NULL,
    token TEXT,
    prev_run_id TEXT,
    prev_host TEXT,
    prev_pid INTEGER,
    prev_token TEXT,
    reason TEXT NOT NULL DEFAULT ''
);
INSERT INTO "lease_log" VALUES(1,1.79813399932406687738e+09,'acquired','v1-run','vm',26163,'1ab80831f5522931d56d7356940e7468',NULL,NULL,NULL,NULL,'');
INSERT INTO "lease_log" VALUES(2,1.79813399935865068438e+09,'released','v1-run','vm',26163,'1ab80831f5522931d56d7356940e7468',NULL,NULL,NULL,NULL,'');
CREATE TABLE measurements (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    part_row INTEGER NOT NULL REFERENCES parts (id),
    entity TEXT NOT NULL,
    setting_index INTEGER NOT NULL,
    attempt INTEGER NOT NULL,
    ok INTEGER NOT NULL,
    length_px REAL,
    length_mm REAL,
    quality TEXT NOT NULL,
    p_conform REAL,
    decision TEXT NOT NULL,
    final INTEGER NOT NULL,
    final_decision TEXT,
    reason TEXT,
    nominal_mm REAL NOT NULL,
    tolerance_mm REAL NOT NULL,
    threshold REAL NOT NULL,
    planned_mean_mm REAL,
    planned_sd_mm REAL,
    image_ref TEXT,
    measured_at REAL NOT NULL
);
INSERT INTO "measurements" VALUES(1,1,'w',0,0,1,500.0,10.001,'{"contrast": 0.5}',0.99,'accept',1,'accept','',10.0,0.01,0.95,0.0,0.002,NULL,1101.5);
INSERT INTO "measurements" VALUES(2,2,'w',0,0,1,500.0,10.001,'{"contrast": 0.5}',0.99,'reject',1,'reject','',10.0,0.01,0.95,0.0,0.002,NULL,1102.5);
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
INSERT INTO "meta" VALUES('schema_version','1');
CREATE TABLE parts (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    part_id TEXT NOT NULL,
    run_id TEXT NOT NULL,
    recipe_digest TEXT NOT NULL,
    plan_digest TEXT NOT NULL,
    started_at REAL NOT NULL,
    ended_at REAL,
    state TEXT NOT NULL CHECK (state IN ('in_progress', 'done')),
    verdict TEXT CHECK (verdict IN ('pass', 'reject')),
    result_code INTEGER,
    result_name TEXT,
    reason TEXT,
    recovered INTEGER NOT NULL DEFAULT 0,
    plc_verdict TEXT,
    plc_result_code INTEGER,
    plc_part_id TEXT,
    plc_acked INTEGER
);
INSERT INTO "parts" VALUES(1,'101','v1-run','rd','pd',1101.0,1102.0,'done','pass',0,'OK','',0,'pass',0,'101',1);
INSERT INTO "parts" VALUES(2,'102','v1-run','rd','pd',1102.0,1103.0,'done','reject',1,'REJECT_OUT_OF_TOLERANCE','',0,'reject',1,'102',1);
INSERT INTO "parts" VALUES(3,'103','v1-run','rd','pd',1103.0,NULL,'in_progress',NULL,NULL,NULL,NULL,0,NULL,NULL,NULL,NULL);
CREATE TABLE station_fault (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    latched_at REAL NOT NULL,
    run_id TEXT NOT NULL,
    code INTEGER,
    code_name TEXT,
    device TEXT,
    reason TEXT NOT NULL,
    cleared_at REAL,
    cleared_by_run TEXT
);
INSERT INTO "station_fault" VALUES(1,1.79813399935219407079e+09,'v1-run',50,'FAULT_PLC','plc','FAULT_PLC: plc connect failed',NULL,NULL);
CREATE INDEX parts_started ON parts (started_at);
CREATE INDEX parts_state ON parts (state);
CREATE INDEX measurements_part ON measurements (part_row);
DELETE FROM "sqlite_sequence";
INSERT INTO "sqlite_sequence" VALUES('lease_log',2);
INSERT INTO "sqlite_sequence" VALUES('parts',3);
INSERT INTO "sqlite_sequence" VALUES('measurements',2);
INSERT INTO "sqlite_sequence" VALUES('station_fault',1);
COMMIT;
