"""Curation: discovery, crash-isolated per-file work, executors, the resume cache, filters, dedup,
sampling, the pipeline and its report. Files are read through ``rigbench.formats``, rows written
through ``rigbench.dataset``, categories inferred by ``rigbench.semantics``."""
