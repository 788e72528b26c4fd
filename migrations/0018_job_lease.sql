-- Job leases (issue 15): a running job is held until `lease_until`, which its worker moves on
-- while it works. On PostgreSQL several replicas share the queue: one finding a job whose lease
-- has run out (its worker died) queues it again, and none touches another's live job.
ALTER TABLE inference_jobs ADD COLUMN lease_until TEXT;
