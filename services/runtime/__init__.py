"""What every pushlab process stands on: the service node base (bus session, heartbeat, logs), starting and
stopping processes, the hub's access control and lab secrets, lab sessions on disk, status watching, stop
signals and child death, the `pushlab` command framework, goal lines and plots. It imports only `protocols`
and `lab_config`; the services and tools import it."""
