"""The contract between processes: key expressions, wire payloads, Zenoh transport and
process lifecycle, identity (ACL and credentials). Imported by every process, robots included."""
