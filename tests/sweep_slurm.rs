//! The Slurm backend against a real single-node Slurm.
