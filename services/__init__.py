"""The lab's services: one folder each (config, pure logic, bus wiring, CLI)."""
