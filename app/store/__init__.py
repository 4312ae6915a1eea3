"""The workspace on disk: motions, the job history, session state, preconditions (ETags), a
sweep's journal and a result's files."""
