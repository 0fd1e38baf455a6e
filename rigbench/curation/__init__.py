"""Curation: loaders, filters, categories, dedup, pipeline, shards, split."""
