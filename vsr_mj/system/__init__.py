"""Files and records (atomic writes, bounded reads, the folder lock), cores and memory, the GL back-end, a memo."""
