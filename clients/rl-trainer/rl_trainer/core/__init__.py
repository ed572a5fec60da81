"""The hint path every domain shares: the client, hint sources, the wrapper that puts
hints into observations, the schedule, hint quality, the ledger and the local server."""
