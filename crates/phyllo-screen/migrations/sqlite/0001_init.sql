-- phyllo screening platform, schema version 1 (SQLite). The PostgreSQL file of the same
-- version creates the same tables, columns and constraints.
CREATE TABLE config_spec (
    scope TEXT NOT NULL,
    key TEXT NOT NULL,
    kind TEXT NOT NULL,
    unit TEXT NOT NULL,
    default_json TEXT NOT NULL,
    min_value DOUBLE PRECISION,
    max_value DOUBLE PRECISION,
    source TEXT NOT NULL,
    description TEXT NOT NULL,
    PRIMARY KEY (scope, key)
);
CREATE TABLE config (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    scope TEXT NOT NULL,
    hash TEXT NOT NULL UNIQUE,
    body TEXT NOT NULL,
    created_us BIGINT NOT NULL
);
CREATE TABLE campaign (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL UNIQUE,
    state TEXT NOT NULL,
    layout_csv TEXT NOT NULL,
    created_us BIGINT NOT NULL
);
CREATE TABLE campaign_config (
    campaign_id BIGINT NOT NULL REFERENCES campaign (id),
    role TEXT NOT NULL,
    config_id BIGINT NOT NULL REFERENCES config (id),
    PRIMARY KEY (campaign_id, role)
);
CREATE TABLE rules (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    campaign_id BIGINT NOT NULL REFERENCES campaign (id),
    kind TEXT NOT NULL,
    on_job_type TEXT NOT NULL,
    on_state TEXT NOT NULL,
    creates TEXT,
    code TEXT,
    params TEXT NOT NULL
);
CREATE TABLE blob (
    hash TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    origin TEXT NOT NULL,
    size_bytes BIGINT NOT NULL,
    created_us BIGINT NOT NULL
);
CREATE TABLE observation (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    campaign_id BIGINT NOT NULL REFERENCES campaign (id),
    capture TEXT NOT NULL,
    time_h DOUBLE PRECISION NOT NULL,
    plate TEXT NOT NULL,
    well TEXT NOT NULL,
    source_first TEXT NOT NULL,
    source_second TEXT NOT NULL,
    source_first_ref TEXT,
    source_second_ref TEXT,
    first_blob TEXT,
    second_blob TEXT,
    first_ref_blob TEXT,
    second_ref_blob TEXT,
    status TEXT NOT NULL,
    created_us BIGINT NOT NULL,
    UNIQUE (campaign_id, capture, plate, well)
);
CREATE INDEX observation_well ON observation (campaign_id, plate, well, time_h);
CREATE TABLE plant (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    campaign_id BIGINT NOT NULL REFERENCES campaign (id),
    plant_key TEXT NOT NULL,
    plate TEXT NOT NULL,
    well TEXT NOT NULL,
    disc_index BIGINT NOT NULL,
    last_x_px DOUBLE PRECISION NOT NULL,
    last_y_px DOUBLE PRECISION NOT NULL,
    UNIQUE (campaign_id, plant_key)
);
CREATE TABLE plant_observation (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    observation_id BIGINT NOT NULL REFERENCES observation (id),
    plant_id BIGINT NOT NULL REFERENCES plant (id),
    disc_order BIGINT NOT NULL,
    matched BIGINT NOT NULL,
    centroid_x_px DOUBLE PRECISION NOT NULL,
    centroid_y_px DOUBLE PRECISION NOT NULL,
    r_max_px DOUBLE PRECISION NOT NULL,
    roi_x BIGINT NOT NULL,
    roi_y BIGINT NOT NULL,
    roi_width BIGINT NOT NULL,
    roi_height BIGINT NOT NULL,
    mask_blob TEXT NOT NULL,
    crop_blob TEXT NOT NULL,
    a2d_px BIGINT NOT NULL,
    a2d_mm2 DOUBLE PRECISION,
    a3d_mm2 DOUBLE PRECISION,
    mean_z_mm DOUBLE PRECISION,
    status TEXT NOT NULL,
    UNIQUE (observation_id, disc_order)
);
CREATE TABLE job (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    campaign_id BIGINT REFERENCES campaign (id),
    observation_id BIGINT REFERENCES observation (id),
    job_type TEXT NOT NULL,
    state TEXT NOT NULL,
    priority BIGINT NOT NULL,
    attempt BIGINT NOT NULL,
    failures BIGINT NOT NULL,
    rescues BIGINT NOT NULL,
    max_attempts BIGINT NOT NULL,
    owner TEXT,
    lease_until_us BIGINT,
    run_after_us BIGINT NOT NULL,
    dedupe_key TEXT UNIQUE,
    config_hash TEXT,
    input TEXT NOT NULL,
    error TEXT,
    created_us BIGINT NOT NULL,
    started_us BIGINT,
    finished_us BIGINT
);
-- Claims walk the waiting jobs in their order (priority, then age) and stop at the first
-- that may run; the index holds only waiting jobs, so it stays small as finished ones pile up.
CREATE INDEX job_waiting ON job (priority DESC, id) WHERE state IN ('new', 'error');
-- The watchdog's rescue looks at running jobs only.
CREATE INDEX job_running ON job (lease_until_us) WHERE state = 'running';
CREATE INDEX job_observation ON job (observation_id);
CREATE TABLE result (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    job_id BIGINT NOT NULL REFERENCES job (id),
    campaign_id BIGINT,
    subject TEXT NOT NULL,
    job_type TEXT NOT NULL,
    config_hash TEXT NOT NULL,
    body TEXT NOT NULL,
    created_us BIGINT NOT NULL,
    UNIQUE (subject, job_type, config_hash)
);
CREATE TABLE nodes (
    name TEXT PRIMARY KEY,
    host TEXT NOT NULL,
    pid BIGINT NOT NULL,
    state TEXT NOT NULL,
    started_us BIGINT NOT NULL,
    heartbeat_us BIGINT NOT NULL,
    jobs_done BIGINT NOT NULL,
    current_job BIGINT
);
CREATE TABLE logging (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    time_us BIGINT NOT NULL,
    level TEXT NOT NULL,
    source TEXT NOT NULL,
    job_id BIGINT,
    message TEXT NOT NULL
);
CREATE TABLE core_state (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
