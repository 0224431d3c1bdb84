-- phyllo screening platform, schema version 2: the indexes the dashboard's pages read by
-- (a plant's observations; a campaign's latest captures; failed and dead jobs, newest
-- first; finished jobs by time; a job's log lines; the watchdog's warnings).
CREATE INDEX plant_observation_plant ON plant_observation (plant_id);
CREATE INDEX observation_time ON observation (campaign_id, time_h);
CREATE INDEX job_state ON job (state, job_type);
CREATE INDEX job_finished ON job (finished_us) WHERE finished_us IS NOT NULL;
CREATE INDEX logging_job ON logging (job_id) WHERE job_id IS NOT NULL;
CREATE INDEX logging_source ON logging (source, id);
