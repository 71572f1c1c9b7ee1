//! Recorded episodes turned into Rerun recordings.
