"""The hintrl hint server: a FastAPI service that batches, caches and answers hint requests."""
