"""The warm parent: one pre-imported process per host that forks the processes of runs."""
