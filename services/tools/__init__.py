"""The command-line tools above the services: benches, the demo, log review, the monitor, the in-process cell
they compose and the `pushlab` entry point. Only code here imports several services."""
