"""Jobs: the manager and its queue, the worker process, the job kinds, the sweep cells' process
pool and backends, and retention of ended jobs' files."""
