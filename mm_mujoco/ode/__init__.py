"""The ideal model: system (2) integrated by a stiff solver, with outcome events."""
