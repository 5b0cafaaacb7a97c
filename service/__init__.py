"""Parameter-study service: an HTTP API, a durable SQLite job queue and solver workers.

Start it with ``python -m service`` (see :mod:`service.config` for the flags).
Study scripts talk to it through :mod:`service.client`.

This package's ``__init__`` imports nothing heavy, so Dask workers and the
embedded worker processes can import :mod:`service.runner` cheaply.
"""
