"""The API's routers: scenes, sweeps, jobs and health."""
