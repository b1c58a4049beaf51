-- Where a worker runs, for the views: a name (the host, or slurm-JOB_TASK@host) and
-- the Slurm job it belongs to, so `relnav status --slurm-job` lists a job's workers.
ALTER TABLE workers ADD COLUMN name TEXT NOT NULL DEFAULT '';
ALTER TABLE workers ADD COLUMN slurm_job TEXT;
CREATE INDEX workers_slurm_job ON workers (slurm_job);
