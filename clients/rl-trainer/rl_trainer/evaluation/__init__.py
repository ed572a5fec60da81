"""hint-eval: how good a hint source's hints are, offline, for any domain."""
