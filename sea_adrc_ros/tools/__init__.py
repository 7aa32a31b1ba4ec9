"""Tools: compose nodes, run scenarios, read bags; they consume RunRecords only."""
