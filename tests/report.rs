//! Designs, region importance and the report of a sweep.
