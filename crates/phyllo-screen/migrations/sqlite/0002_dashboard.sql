-- phyllo screening platform, schema version 2: the indexes the dashboard's pages read by
-- (a plant's observations; failed and dead jobs, newest first; finished jobs by time).
CREATE INDEX plant_observation_plant ON plant_observation (plant_id);
CREATE INDEX job_state ON job (state, id);
CREATE INDEX job_finished ON job (finished_us) WHERE finished_us IS NOT NULL;
