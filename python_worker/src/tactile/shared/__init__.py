"""What every part of the worker shares: typed views of the Rust core (regions, objects, settings,
specs, results, the protocol), atomic file writes, the protocol's stdout, PNG output and
quaternions."""
