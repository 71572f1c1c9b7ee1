"""Episodes and the viewer: evaluation episodes recorded as MCAP (protobuf, Foxglove schemas),
read back, and shown in the Rerun viewer."""
