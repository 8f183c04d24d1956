"""The host agent: runs the services a lab file places on one of its `[hosts]` machines (`pushlab host join`)."""
